#!/usr/bin/env python3
"""Build the native module (CMake, Release) and pack the installable add-on zip.

    python3 build_addon.py            # build/, addon/facetensor/_native*.so, dist/facetensor-<v>-<platform>.zip
    python3 build_addon.py --no-zip   # only build the module in place (for tests in plain Python)

    python3 build_addon.py --python /path/to/python3.13   # also a module for that interpreter

The zip holds one folder, facetensor/, with bl_info (legacy add-on, Blender
3.x) and blender_manifest.toml (extension, Blender 4.2+), the compiled module
and the shared libraries it needs that a bare Linux may lack (OpenMesh,
OpenBLAS and its Fortran runtime), found through ldd and loaded through the module's
$ORIGIN rpath. The module is built for the Python running this script and for each
``--python`` (with its own pybind11), side by side: each Blender's interpreter imports the one
of its ABI suffix (Blender 3.4 to 5.0 embed CPython 3.11, 5.1 and later 3.13). ``make build``
adds the Python 3.13 that ``scripts/install_deps.sh`` sets up.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import zipfile

ROOT = os.path.dirname(os.path.abspath(__file__))
PACKAGE = os.path.join(ROOT, "addon", "facetensor")
# Libraries every Linux has; anything else the module links to is shipped.
# The lab (lab/facetensor_lab: evaluation, simulators) is never shipped; these names must not
# reach the zip (they lived in the add-on before).
LAB_NAMES = ("facetensor_lab", "evaluation.py", "simulate.py", "scan_simulator.py")
SYSTEM_LIBS = re.compile(r"^(linux-vdso|libc|libm|libdl|libpthread|librt|libstdc\+\+|libgcc_s|ld-linux)[.-]")


def platform_tag() -> str:
    machine = {"x86_64": "x64", "amd64": "x64", "aarch64": "arm64", "arm64": "arm64"}.get(
        platform.machine().lower(), platform.machine().lower())
    system = {"linux": "linux", "darwin": "macos", "windows": "windows"}[platform.system().lower()]
    return f"{system}-{machine}"


def version() -> str:
    text = open(os.path.join(PACKAGE, "blender_manifest.toml")).read()
    v = re.search(r'^version\s*=\s*"([^"]+)"', text, re.M).group(1)
    init = open(os.path.join(PACKAGE, "__init__.py")).read()
    bl = re.search(r'"version":\s*\((\d+),\s*(\d+),\s*(\d+)\)', init)
    if ".".join(bl.groups()) != v or f'__version__ = "{v}"' not in init:
        sys.exit(f"version mismatch: blender_manifest.toml says {v}, __init__.py bl_info/__version__ differ")
    return v


def run(cmd: list[str]) -> None:
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def interpreter(python: str) -> dict:
    """What a build for ``python`` needs to know of it: its path, version, ABI suffix and pybind11."""
    code = ("import json, sys, sysconfig, pybind11; print(json.dumps({'executable': sys.executable, "
            "'version': list(sys.version_info[:2]), 'suffix': sysconfig.get_config_var('EXT_SUFFIX'), "
            "'pybind11': pybind11.get_cmake_dir()}))")
    out = subprocess.run([python, "-c", code], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{python}: cannot build for this interpreter (it needs pybind11): {out.stderr.strip()}")
    return json.loads(out.stdout)


def build_native(build_dir: str, jobs: int, py: dict) -> str:
    """Build the module for the interpreter ``py`` (``interpreter``) in ``build_dir``; returns its path."""
    run(["cmake", "-S", ROOT, "-B", build_dir, "-DCMAKE_BUILD_TYPE=Release",
         f"-DPython_EXECUTABLE={py['executable']}", f"-Dpybind11_DIR={py['pybind11']}",
         # Debian's OpenMesh config predates CMake 4's minimum policy version.
         "-DCMAKE_POLICY_VERSION_MINIMUM=3.5"])
    run(["cmake", "--build", build_dir, "-j", str(jobs)])
    module = os.path.join(build_dir, "native", "_native" + py["suffix"])
    if not os.path.exists(module):
        sys.exit(f"build finished but {module} is missing")
    return module


def bundled_libraries(module: str) -> list[str]:
    if platform.system() != "Linux":
        return []
    out = subprocess.run(["ldd", module], check=True, capture_output=True, text=True).stdout
    libs = []
    for line in out.splitlines():
        m = re.match(r"\s*(\S+)\s+=>\s+(\S+)", line)
        if not m:
            continue
        name, path = m.groups()
        if path == "not":
            sys.exit(f"{module} needs {name}, which was not found")
        if not SYSTEM_LIBS.match(name):
            libs.append(path)
    return libs


def install_in_place(modules: list[str]) -> list[str]:
    """Copy the modules (one per interpreter) and the libraries they need into addon/facetensor
    (git ignores them)."""
    for old in os.listdir(PACKAGE):  # stale builds and libraries an older build needed
        if (old.startswith("_native") and old.endswith((".so", ".pyd"))) or re.match(r"lib.*\.so(\.|$)", old):
            os.remove(os.path.join(PACKAGE, old))
    shipped = []
    for module in modules:
        shutil.copy2(module, PACKAGE)
        shipped.append(os.path.basename(module))
        for lib in bundled_libraries(module):
            name = os.path.basename(lib)  # the soname ldd resolved, e.g. libOpenMeshCore.so.9.0
            if name not in shipped:
                shutil.copy2(os.path.realpath(lib), os.path.join(PACKAGE, name))
                shipped.append(name)
    return shipped


def pack(zip_path: str) -> None:
    os.makedirs(os.path.dirname(zip_path), exist_ok=True)
    with zipfile.ZipFile(zip_path, "w", zipfile.ZIP_DEFLATED) as z:
        for folder, dirs, files in os.walk(PACKAGE):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for f in sorted(files):
                if f.endswith(".pyc"):
                    continue
                full = os.path.join(folder, f)
                z.write(full, os.path.join("facetensor", os.path.relpath(full, PACKAGE)))
        lab = [n for n in z.namelist() if any(part in LAB_NAMES for part in n.split("/"))]
    if lab:
        os.remove(zip_path)
        sys.exit(f"{zip_path}: the lab must not be shipped, but the add-on holds {', '.join(lab)}")
    print(f"wrote {zip_path} ({os.path.getsize(zip_path) / 1e6:.1f} MB)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", default=os.path.join(ROOT, "build"))
    ap.add_argument("--dist-dir", default=os.path.join(ROOT, "dist"))
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--no-zip", action="store_true", help="build the module in place only")
    ap.add_argument("--python", action="append", default=[],
                    help="also build for this interpreter (Blender 5.1+ embeds CPython 3.13); repeatable")
    args = ap.parse_args()
    v = version()
    modules = [build_native(args.build_dir, args.jobs, interpreter(sys.executable))]
    for python in args.python:
        py = interpreter(python)
        major, minor = py["version"]
        if (major, minor) != sys.version_info[:2]:
            modules.append(build_native(f"{args.build_dir}-cp{major}{minor}", args.jobs, py))
    shipped = install_in_place(modules)
    print("in place:", ", ".join(shipped))
    if not args.no_zip:
        pack(os.path.join(args.dist_dir, f"facetensor-{v}-{platform_tag()}.zip"))


if __name__ == "__main__":
    main()
