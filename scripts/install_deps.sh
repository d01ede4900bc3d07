#!/usr/bin/env bash
# Install what building, testing or benchmarking needs, skipping what is there.
#   scripts/install_deps.sh           apt + pip packages for build, tests and demo
#   scripts/install_deps.sh --bench   also the benchmark peers (requirements-bench.txt)
#   scripts/install_deps.sh --fuzz    also atheris, for make fuzz (requirements-fuzz.txt)
#   scripts/install_deps.sh --py313   also .venv-py313 (Blender 5.1+'s Python) for make build and test-bpy313
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}

APT_PACKAGES=(blender cmake doctest-dev g++ make libeigen3-dev libopenmesh-dev libopenblas-dev libsuitesparse-dev libstb-dev python3-numpy python3-pytest)
# make fuzz: clang and its sanitizer/libFuzzer runtimes, for the instrumented native module
[[ "${1:-}" == "--fuzz" ]] && APT_PACKAGES+=(clang libclang-rt-dev)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "deps: installing Debian packages: ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "deps: need root (or sudo) for apt-get" >&2; exit 1; }
    SUDO=sudo
  fi
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "deps: Debian packages present (${APT_PACKAGES[*]})"
fi

pip_missing() {  # the lines of a requirements file that this Python does not satisfy
  "$PYTHON" - "$1" <<'PY'
import re, sys
from importlib import metadata
for line in open(sys.argv[1]):
    req = line.split("#")[0].strip()
    if not req:
        continue
    name, op, want = re.match(r"([A-Za-z0-9_.-]+)\s*(==|>=)?\s*(\S*)", req).groups()
    try:
        have = metadata.version(name)
    except metadata.PackageNotFoundError:
        print(req); continue
    key = lambda v: tuple(int(x) for x in re.findall(r"\d+", v)[:3])
    if (op == "==" and have != want) or (op == ">=" and key(have) < key(want)):
        print(req)
PY
}

files=(requirements-dev.txt)
[[ "${1:-}" == "--bench" ]] && files+=(requirements-bench.txt)
[[ "${1:-}" == "--fuzz" ]] && files+=(requirements-fuzz.txt)
for f in "${files[@]}"; do
  mapfile -t need < <(pip_missing "$f")
  if ((${#need[@]})); then
    echo "deps: pip installing for $("$PYTHON" -c 'import sys; print(sys.executable)'): ${need[*]}"
    "$PYTHON" -m pip install -q "${need[@]}"
  else
    echo "deps: pip packages of $f present"
  fi
done

# Python 3.13 beside the main Python: Blender 5.1+ embeds it. The module is built for it too and the
# Blender tests run in PyPI's bpy for it (requirements-py313.txt), in a venv of the machine's 3.13.
PY313_VENV=${PY313_VENV:-$PWD/.venv-py313}
if [[ "${1:-}" == "--py313" ]]; then
  if ! "$PY313_VENV/bin/python" -m pip --version >/dev/null 2>&1; then  # none yet, or half made
    rm -rf "$PY313_VENV"
    py313=""
    candidates=($(command -v python3.13 || true))  # a pyenv shim is there, and may not run: each is tried
    if command -v pyenv >/dev/null; then
      for v in $(pyenv versions --bare 2>/dev/null | grep -E '^3\.13(\.|$)' | sort -rV); do
        p=$(pyenv prefix "$v" 2>/dev/null) || continue  # a broken version: the next one
        candidates+=("$p/bin/python3.13")
      done
    fi
    for c in "${candidates[@]}"; do
      if "$c" -c 'import sys, venv; sys.exit(sys.version_info[:2] != (3, 13))' 2>/dev/null; then py313=$c; break; fi
    done
    if [ -z "$py313" ]; then
      echo "deps: no Python 3.13 on this machine (not python3.13 on PATH, nor a pyenv 3.13): the module for" \
           "Blender 5.1+ cannot be built and its tests cannot run. Install a CPython 3.13 (e.g. pyenv install" \
           "3.13), or point PY313_VENV at a venv of one." >&2
      exit 1
    fi
    echo "deps: making $PY313_VENV from $py313 (Blender 5.1+ embeds CPython 3.13)"
    "$py313" -m venv "$PY313_VENV"
  fi
  mapfile -t need < <(PYTHON="$PY313_VENV/bin/python" pip_missing requirements-py313.txt)
  if ((${#need[@]})); then
    echo "deps: pip installing for $PY313_VENV/bin/python: ${need[*]}"
    "$PY313_VENV/bin/python" -m pip install -q "${need[@]}"
  else
    echo "deps: pip packages of requirements-py313.txt present in $PY313_VENV"
  fi
fi
