# facetensor: every target installs what it needs first (scripts/install_deps.sh skips what is there).
SHELL := /bin/bash
PYTHON ?= python3
BLENDER ?= blender
# The ICT Face Model Light; see README "Data". Defaults to the copy beside the repository.
FACETENSOR_ICT ?= $(abspath $(CURDIR)/../shared/data/ict-facekit)
export FACETENSOR_ICT PYTHON
OUT ?= out
DEMO_SUBJECTS ?= 50
DEMO_TRAIN ?= 40

.PHONY: all deps deps-py313 build lint test test-cpp test-sanitize test-python test-bpy test-bpy313 test-blender demo bench clean

all: build

deps:
	@bash scripts/install_deps.sh

deps-py313: deps  # the Python 3.13 venv the zip's second module is built for and bpy 5.2.3 is tested in
	@bash scripts/install_deps.sh --py313

# Python 3.13 (Blender 5.1+), a venv scripts/install_deps.sh makes from the machine's 3.13
PY313 ?= $(CURDIR)/.venv-py313/bin/python

build: deps-py313
	$(PYTHON) build_addon.py --python $(PY313)

test: build
	$(MAKE) --no-print-directory lint test-cpp test-python test-bpy test-bpy313 test-blender

JOBS ?= $(shell nproc)

lint:  # ruff check with ruff.toml (pyflakes, pycodestyle, bugbear, import order, mccabe 10, pyupgrade, docstrings);
       # lizard: no C++ function above cyclomatic complexity 15
	$(PYTHON) -m ruff check .
	$(PYTHON) -m lizard -C 15 -w native/src native/include native/python native/tests

test-cpp:  # the C++ tests (native/tests, doctest) in ./build, through ctest
	@echo "== native/tests (C++)"
	@test -f build/CMakeCache.txt || $(PYTHON) build_addon.py --no-zip
	cmake --build build --target facetensor_tests -j $(JOBS)
	ctest --test-dir build --output-on-failure

# The core library, the C++ tests and the Python suite under AddressSanitizer + UndefinedBehaviorSanitizer
# (gcc), in their own build folder; any report fails the run. Eigen's bounds assertions are on (no
# NDEBUG). Python itself is not instrumented: libasan is preloaded, and leak detection is off in the
# Python run (the interpreter's own allocations at exit would be reported). The sanitized module sits in
# build-sanitize/addon/facetensor (a copy of the package), so ./addon keeps the release one.
SANITIZE_FLAGS := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
SANITIZE_ENV := ASAN_OPTIONS=halt_on_error=1:detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    LSAN_OPTIONS=suppressions=$(CURDIR)/native/tests/lsan.supp
# libstdc++ preloaded beside ASan: else ASan's __cxa_throw interceptor finds no real one to call and
# the first C++ exception from the module aborts ("CHECK failed: asan_interceptors.cpp:320").
SANITIZE_PYTHON_ENV := LD_PRELOAD="$$(gcc -print-file-name=libasan.so) $$(gcc -print-file-name=libstdc++.so)" \
    ASAN_OPTIONS=halt_on_error=1:detect_leaks=0 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
SANITIZE_PYTEST ?= tests/native tests/python
test-sanitize: deps
	@echo "== native/tests (C++) under ASan + UBSan"
	cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" \
	    -DCMAKE_CXX_FLAGS="$(SANITIZE_FLAGS)" -DCMAKE_EXE_LINKER_FLAGS="$(SANITIZE_FLAGS)" \
	    -DCMAKE_SHARED_LINKER_FLAGS="$(SANITIZE_FLAGS)" -DCMAKE_MODULE_LINKER_FLAGS="$(SANITIZE_FLAGS)" \
	    -DPython_EXECUTABLE=$$($(PYTHON) -c 'import sys; print(sys.executable)') \
	    -Dpybind11_DIR=$$($(PYTHON) -m pybind11 --cmakedir) -DCMAKE_POLICY_VERSION_MINIMUM=3.5
	$(SANITIZE_ENV) cmake --build build-sanitize --target facetensor_tests _native -j $(JOBS)
	$(SANITIZE_ENV) ctest --test-dir build-sanitize --output-on-failure
	@echo "== $(SANITIZE_PYTEST) under ASan + UBSan"
	rm -rf build-sanitize/addon && mkdir -p build-sanitize/addon
	cp -r addon/facetensor build-sanitize/addon/ && rm -f build-sanitize/addon/facetensor/*.so*
	cp build-sanitize/native/_native*.so build-sanitize/addon/facetensor/
	$(SANITIZE_PYTHON_ENV) $(PYTHON) -m pytest -o pythonpath="build-sanitize/addon lab" -p no:cacheprovider \
	    $(SANITIZE_PYTEST)

# Coverage-guided fuzzing of every reader of a user's file (fuzz/harnesses.py, atheris): FUZZ_SECONDS
# per harness on corpora fuzz/make_corpus.py generates in build-fuzz/; a finding (crash, exception
# outside the error contract, hang, memory beyond FUZZ_RSS_MB) stops the run and is left in
# build-fuzz/findings/. FUZZ_NATIVE=1 (the default) runs them on the native module built with clang
# -fsanitize=address,undefined,fuzzer-no-link in build-fuzz/native (C++ coverage guides the fuzzer,
# ASan+UBSan check it), atheris's ASan runtime preloaded; FUZZ_NATIVE=0 on the release module
# (Python coverage only). See docs/reliability.md.
FUZZ_SECONDS ?= 60
FUZZ_RSS_MB ?= 2048
FUZZ_TARGETS ?= mesh landmarks model registered_set
FUZZ_NATIVE ?= 1
# FUZZ_RUNS=N: N inputs from a fixed seed instead of FUZZ_SECONDS, the same inputs every run (CI's pass)
FUZZ_RUNS ?=
# (vptr checks off: they need UBSan's C++ runtime, which atheris's asan_with_fuzzer.so lacks;
# IPO off: pybind11's LTO on the module, with clang's coverage counters, does not link with GNU ld)
FUZZ_FLAGS := -fsanitize=address,undefined,fuzzer-no-link -fno-sanitize=vptr -fno-omit-frame-pointer -g
.PHONY: fuzz
fuzz: build
	@bash scripts/install_deps.sh --fuzz
	PYTHONPATH=addon $(PYTHON) fuzz/make_corpus.py build-fuzz/corpus
	mkdir -p build-fuzz/findings
	@if [ "$(FUZZ_NATIVE)" = 1 ]; then \
	    CC=clang CXX=clang++ cmake -S . -B build-fuzz/native -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE=-O1 \
	        -DCMAKE_CXX_FLAGS="$(FUZZ_FLAGS)" -DCMAKE_MODULE_LINKER_FLAGS="$(FUZZ_FLAGS)" \
	        -DCMAKE_SHARED_LINKER_FLAGS="$(FUZZ_FLAGS)" -DFACETENSOR_BUILD_TESTS=OFF -DCMAKE_INTERPROCEDURAL_OPTIMIZATION=OFF \
	        -DPython_EXECUTABLE=$$($(PYTHON) -c 'import sys; print(sys.executable)') \
	        -Dpybind11_DIR=$$($(PYTHON) -m pybind11 --cmakedir) -DCMAKE_POLICY_VERSION_MINIMUM=3.5 >/dev/null && \
	    cmake --build build-fuzz/native --target _native -j $(JOBS) && \
	    rm -rf build-fuzz/addon && mkdir -p build-fuzz/addon && cp -r addon/facetensor build-fuzz/addon/ && \
	    rm -f build-fuzz/addon/facetensor/*.so* && cp build-fuzz/native/native/_native*.so build-fuzz/addon/facetensor/ \
	    || exit 1; fi
	for t in $(FUZZ_TARGETS); do echo "== fuzz $$t ($(if $(FUZZ_RUNS),$(FUZZ_RUNS) inputs from seed 1,$(FUZZ_SECONDS) s))"; \
	    if [ "$(FUZZ_NATIVE)" = 1 ]; then \
	        env=(PYTHONPATH=build-fuzz/addon ASAN_OPTIONS=detect_leaks=0:allocator_may_return_null=1 \
	             UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
	             LD_PRELOAD=$$($(PYTHON) -c 'import atheris; print(atheris.path())')/asan_with_fuzzer.so); \
	    else env=(PYTHONPATH=addon); fi; \
	    env "$${env[@]}" $(PYTHON) fuzz/harnesses.py $$t build-fuzz/corpus/$$t \
	        $(if $(FUZZ_RUNS),-runs=$(FUZZ_RUNS) -seed=1,-max_total_time=$(FUZZ_SECONDS)) \
	        -timeout=10 -rss_limit_mb=$(FUZZ_RSS_MB) -print_final_stats=1 \
	        -artifact_prefix=build-fuzz/findings/$$t- || exit 1; done

test-python:  # native core and bpy-free layers, plain Python
	@echo "== tests/native tests/python"
	$(PYTHON) -m pytest

test-bpy:  # the Blender tests on PyPI's bpy
	@echo "== tests/blender in bpy $$($(PYTHON) -c 'import importlib.metadata as m; print(m.version("bpy"))')"
	$(PYTHON) -m pytest tests/blender

test-bpy313: deps-py313  # the same tests in PyPI's bpy for Python 3.13 (Blender 5.2 LTS, numpy 2)
	@echo "== tests/blender in bpy $$($(PY313) -c 'import importlib.metadata as m; print(m.version("bpy"))') (Python 3.13)"
	$(PY313) -m pytest tests/blender

test-blender:  # the same tests in the Blender binary (Debian's 3.4)
	BLENDER=$(BLENDER) bash scripts/blender_tests.sh

demo: build
	@test -d "$(FACETENSOR_ICT)" || { echo "ICT data not found at $(FACETENSOR_ICT): see README, Data"; exit 1; }
	PYTHONPATH=addon:lab $(PYTHON) -m facetensor_lab simulate --out $(OUT)/simulated --subjects $(DEMO_SUBJECTS) \
	    --expressions HA --overwrite
	PYTHONPATH=addon:lab $(PYTHON) -m facetensor_lab train-two-class --data $(OUT)/simulated --classes NE HA \
	    --levels 4 --train-subjects $(DEMO_TRAIN) --out $(OUT)/happiness.npz
	tmp=$$(mktemp -d) && BLENDER_USER_CONFIG=$$tmp/config BLENDER_USER_SCRIPTS=$$tmp/scripts \
	    BLENDER_USER_EXTENSIONS=$$tmp/extensions $(BLENDER) -b --factory-startup --python-exit-code 1 \
	    --python scripts/demo_blender.py -- --model $(OUT)/happiness.npz \
	    --face $(OUT)/simulated/S$$(printf %04d $(DEMO_SUBJECTS))/S$$(printf %04d $(DEMO_SUBJECTS))_NE00.ply \
	    --out $(OUT) | grep -v '^Fra:'; rc=$${PIPESTATUS[0]}; rm -rf $$tmp; exit $$rc

# The paper's claims as numbers (docs/evaluation.md): held-out table (Markdown, CSV), plot and
# Blender renders under $(OUT)/eval, on the simulated set.
EVAL_SUBJECTS ?= 100
EVAL_TRAIN ?= 80
EVAL_SEED ?= 0
.PHONY: eval
eval: build
	@test -d "$(FACETENSOR_ICT)" || { echo "ICT data not found at $(FACETENSOR_ICT): see README, Data"; exit 1; }
	PYTHONPATH=addon:lab $(PYTHON) scripts/eval.py --subjects $(EVAL_SUBJECTS) --train $(EVAL_TRAIN) \
	    --seed $(EVAL_SEED) --out $(OUT)/eval --blender $(BLENDER)

# Registration on simulated raw scans (docs/registration.md): correspondence error in mm per kind
# of corruption and method, as Markdown and CSV under $(OUT)/registration.
REG_SUBJECTS ?= 4
JAMES ?= $(abspath $(CURDIR)/../shared/data/scans/james)
.PHONY: eval-registration
eval-registration: build
	@test -d "$(FACETENSOR_ICT)" || { echo "ICT data not found at $(FACETENSOR_ICT): see README, Data"; exit 1; }
	PYTHONPATH=addon:lab $(PYTHON) scripts/eval_registration.py --subjects $(REG_SUBJECTS) --seed $(EVAL_SEED) \
	    --out $(OUT)/registration
	@# the real james scan: registered, reported, rendered (scan | template before | result) to PNG
	@test -f "$(JAMES)/james.obj" || { echo "james scan not found at $(JAMES): see README, Data"; exit 1; }
	tmp=$$(mktemp -d) && BLENDER_USER_CONFIG=$$tmp/config BLENDER_USER_SCRIPTS=$$tmp/scripts \
	    BLENDER_USER_EXTENSIONS=$$tmp/extensions $(BLENDER) -b --factory-startup --python-exit-code 1 \
	    --python scripts/register_scan_blender.py -- --scan $(JAMES)/james.obj --landmarks $(JAMES)/james.ljson \
	    --out $(OUT)/registration/james.blend --png $(OUT)/registration/james.png | grep -v '^Fra:'; \
	    rc=$${PIPESTATUS[0]}; rm -rf $$tmp; exit $$rc

# Correspondence drift between one person's neutral and expression registrations (docs/registration.md):
# simulated subjects outside the model's span and the real face-poses person, under $(OUT)/consistency.
CONS_SUBJECTS ?= 3
.PHONY: eval-consistency
eval-consistency: build
	@test -d "$(FACETENSOR_ICT)" || { echo "ICT data not found at $(FACETENSOR_ICT): see README, Data"; exit 1; }
	PYTHONPATH=addon:lab $(PYTHON) scripts/eval_consistency.py --subjects $(CONS_SUBJECTS) --seed $(EVAL_SEED) \
	    --out $(OUT)/consistency

# The photo fit (docs/photo.md): synthetic photos with known faces, the james scan seen frontally, the
# real photos, and eos-py 1.5.0 side by side (when installed: requirements-bench.txt); then the texture
# and lighting evaluation (eval-photo-texture) and, for the real photos, the overlays, textured views
# and figure 10's frowning <-> smiling strip, rendered by Cycles (CPU) in Blender background; under $(OUT)/photo.
PHOTO_STRIPS ?= einstein,breakingbad,takeo,lenna
.PHONY: eval-photo
eval-photo: build eval-photo-texture
	@test -d "$(FACETENSOR_ICT)" || { echo "ICT data not found at $(FACETENSOR_ICT): see README, Data"; exit 1; }
	PYTHONPATH=addon:lab $(PYTHON) scripts/eval_photo.py --seed $(EVAL_SEED) --out $(OUT)/photo
	FACETENSOR_ICT=$(FACETENSOR_ICT) $(BLENDER) -b --factory-startup --python-exit-code 1 \
	    --python scripts/photo_figures.py -- --out $(OUT)/photo --strip $(PHOTO_STRIPS) > $(OUT)/photo/figures.log 2>&1 \
	    || { tail -30 $(OUT)/photo/figures.log; exit 1; }
	@grep -e '^einstein' -e '^breakingbad' -e '^takeo' -e '^lenna' $(OUT)/photo/figures.log

# Texture and lighting from Cycles renders with known truth (docs/photo-texture.md): lighting
# direction error in degrees and albedo error, as JSON and Markdown under $(OUT)/photo.
.PHONY: eval-photo-texture
eval-photo-texture: build
	@test -d "$(FACETENSOR_ICT)" || { echo "ICT data not found at $(FACETENSOR_ICT): see README, Data"; exit 1; }
	FACETENSOR_ICT=$(FACETENSOR_ICT) PYTHONPATH=addon $(PYTHON) scripts/eval_photo_texture.py --out $(OUT)/photo \
	    | grep -v '^Fra:'

# Benchmarks compare against peers on pip's numpy (OpenBLAS); these two variables,
# set on these machines for old OpenBLAS builds, slow a current one: unset for the runs only.
bench: build
	@bash scripts/install_deps.sh --bench
	env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE PYTHONPATH=$(CURDIR)/addon:$(CURDIR)/lab $(PYTHON) bench/run_all.py

clean:
	rm -rf build build-sanitize dist $(OUT) addon/facetensor/_native*.so addon/facetensor/lib*.so*
