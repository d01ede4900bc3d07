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

.PHONY: all deps build test test-python test-bpy test-blender demo bench clean

all: build

deps:
	@bash scripts/install_deps.sh

build: deps
	$(PYTHON) build_addon.py

test: build
	$(MAKE) --no-print-directory test-python test-bpy test-blender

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
	rm -rf build dist $(OUT) addon/facetensor/_native*.so addon/facetensor/lib*.so*
