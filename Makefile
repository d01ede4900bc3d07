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

.PHONY: all deps build lint test test-cpp test-sanitize test-python test-bpy test-blender demo bench clean

all: build

deps:
	@bash scripts/install_deps.sh

build: deps
	$(PYTHON) build_addon.py

test: build
	$(MAKE) --no-print-directory lint test-cpp test-python test-bpy test-blender

JOBS ?= $(shell nproc)

lint:  # ruff check with ruff.toml (pyflakes, pycodestyle, bugbear, import order)
	$(PYTHON) -m ruff check .

test-cpp:  # the C++ tests (native/tests, doctest) in ./build, through ctest
	@echo "== native/tests (C++)"
	@test -f build/CMakeCache.txt || $(PYTHON) build_addon.py --no-zip
	cmake --build build --target facetensor_tests -j $(JOBS)
	ctest --test-dir build --output-on-failure

# The core library and the C++ tests under AddressSanitizer + UndefinedBehaviorSanitizer (gcc), in
# their own build folder; any report fails the run. Eigen's bounds assertions are on (no NDEBUG).
SANITIZE_FLAGS := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
SANITIZE_ENV := ASAN_OPTIONS=halt_on_error=1:detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    LSAN_OPTIONS=suppressions=$(CURDIR)/native/tests/lsan.supp
test-sanitize: deps
	@echo "== native/tests (C++) under ASan + UBSan"
	cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" \
	    -DCMAKE_CXX_FLAGS="$(SANITIZE_FLAGS)" -DCMAKE_EXE_LINKER_FLAGS="$(SANITIZE_FLAGS)" \
	    -DPython_EXECUTABLE=$$($(PYTHON) -c 'import sys; print(sys.executable)') \
	    -Dpybind11_DIR=$$($(PYTHON) -m pybind11 --cmakedir) -DCMAKE_POLICY_VERSION_MINIMUM=3.5
	$(SANITIZE_ENV) cmake --build build-sanitize --target facetensor_tests -j $(JOBS)
	$(SANITIZE_ENV) ctest --test-dir build-sanitize --output-on-failure

test-python:  # native core and bpy-free layers, plain Python
	@echo "== tests/native tests/python"
	$(PYTHON) -m pytest

test-bpy:  # the Blender tests on PyPI's bpy
	@echo "== tests/blender in bpy $$($(PYTHON) -c 'import importlib.metadata as m; print(m.version("bpy"))')"
	$(PYTHON) -m pytest tests/blender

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
