# Basis Lighting: make demo | make test | make test-core | make test-all | make soak | make bench | make zip
# BLENDER picks the Blender line: each has its bpy wheel, its Python and its own venv.
BLENDER ?= 5.3
LINES := $(sort $(basename $(notdir $(wildcard requirements/[0-9]*.txt))))
# The interpreter of the line's venv; when empty, tools/find-python looks on PATH, then in pyenv.
PYTHON ?=
VENV := .venv/$(BLENDER)
PY := $(VENV)/bin/python
# (the last line: bpy may log to stdout first, as it does under the test suite)
BLENDER_EXT = $(PY) $$($(PY) -c "import bpy; print(bpy.utils.system_resource('SCRIPTS', path='addons_core/bl_pkg/cli'))" | tail -n 1)/blender_ext.py
FOREST = $$($(PY) -c "import bpy, os; print(os.path.join(bpy.utils.system_resource('DATAFILES', path='studiolights/world'), 'forest.exr'))")

.PHONY: demo test test-core test-all soak bench zip repo clean

$(VENV)/.installed: $(wildcard requirements/$(BLENDER).txt)
	@tools/make-venv $(BLENDER) $(VENV) $(PYTHON)

$(VENV)/.bench: requirements/bench.txt $(VENV)/.installed
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements/bench.txt
	@touch $@

demo: $(VENV)/.installed  ## forest.exr -> demo/forest.json and an EEVEE preview demo/forest.png
	$(PY) convert.py --bands 3 --out demo --render demo/forest.png "$(FOREST)"

wheels/.fetched: requirements/wheels.txt | $(VENV)/.installed
	@tools/fetch-wheels $(PY)

# The engines whose own loaders read the exports (glTF-Validator, Babylon.js, three.js), pinned by the lock file.
CONSUMERS := tests/consumers/node_modules/.installed
$(CONSUMERS): tests/consumers/package.json tests/consumers/package-lock.json
	cd tests/consumers && npm ci --no-audit --no-fund --loglevel=error
	@touch $@

TESTS ?= tests
test: $(VENV)/.installed wheels/.fetched $(CONSUMERS)  ## the suite on one Blender line (BLENDER=5.3 by default), with its share of the heavy tests
	$(PY) -m pytest -q --durations=50 $(TESTS)

test-core: $(VENV)/.installed $(CONSUMERS)  ## the core's tests alone, with `import bpy` blocked: they must not need Blender
	$(PY) -c "import sys; sys.modules['bpy'] = sys.modules['bmesh'] = None; import pytest; sys.exit(pytest.main(['-q', 'tests/core']))"

# test-all runs JOBS lines at once (2 cores: two suites together take about 1.5x one, not 2x), each
# into its own log; the shared wheels, engines and venvs are made first, one at a time. A line that
# runs past LINE_TIMEOUT seconds (a hang: bpy 4.5 once deadlocked at exit) fails instead of stalling CI.
JOBS ?= 2
LINE_TIMEOUT ?= 2400
# The core suite needs no Blender: only a line's Python, numpy and OpenImageIO (requirements/) and its
# bundled HDRIs reach it. 4.5's Python and packages are 4.2's and its HDRIs 5.3's, and 5.0's are all
# 4.5's, so test-all runs only the Blender tests on those two (the core suite is 140 s a line alone).
CORE_REPEATS := 4.5 5.0
LOGS := build/test-logs
test-all:  ## the whole suite on every tested line, each in its own venv, JOBS at a time; all run, then any failure fails
	@for line in $(LINES); do $(MAKE) --no-print-directory .venv/$$line/.installed BLENDER=$$line PYTHON= || exit 1; done
	@$(MAKE) --no-print-directory wheels/.fetched $(CONSUMERS)
	@rm -rf $(LOGS) && mkdir -p $(LOGS)
	@printf '%s\n' $(LINES) | xargs -P $(JOBS) -I LINE sh -c 'start=$$(date +%s); \
	  case " $(CORE_REPEATS) " in *" LINE "*) tests=tests/blender;; *) tests=tests;; esac; \
	  timeout -k 30 $(LINE_TIMEOUT) $(MAKE) --no-print-directory test BLENDER=LINE PYTHON= TESTS=$$tests > $(LOGS)/LINE.log 2>&1; rc=$$?; \
	  [ $$rc -eq 124 ] && echo "timed out after $(LINE_TIMEOUT) s (LINE_TIMEOUT)" >> $(LOGS)/LINE.log; \
	  [ $$rc -eq 0 ] || touch $(LOGS)/LINE.failed; \
	  echo "Blender LINE: $$(tail -n 1 $(LOGS)/LINE.log) ($$(( $$(date +%s) - start )) s)"'
	@for line in $(LINES); do echo "=== Blender $$line"; cat $(LOGS)/$$line.log; done
	@failed=$$(cd $(LOGS) && ls *.failed 2>/dev/null | sed 's/.failed//' | tr '\n' ' '); \
	if [ -n "$$failed" ]; then echo "FAILED on Blender $$failed"; exit 1; fi; echo "passed on Blender $(LINES)"

SEQUENCES ?= 40
STEPS ?= 20
soak: $(VENV)/.installed wheels/.fetched  ## the stateful test of artist actions at length: SEQUENCES sequences of STEPS steps
	BASIS_LIGHTING_EVERY_TEST=1 BASIS_LIGHTING_SEQUENCES=$(SEQUENCES) BASIS_LIGHTING_STEPS=$(STEPS) $(PY) -m pytest -q -s tests/blender/test_stateful.py

bench: $(VENV)/.bench  ## speed, accuracy, live update, trade-off, batch, library, world, Haar, specular, specular-bands, per-frame, transfer, shadow, EEVEE-against-preview and materials benchmarks (bench/out/)
	$(PY) bench/projection.py --out bench/out
	$(PY) bench/accuracy.py --out bench/out
	$(PY) bench/live_update.py --out bench/out
	$(PY) bench/tradeoff.py --out bench/out
	$(PY) bench/batch.py --out bench/out
	$(PY) bench/worlds.py --out bench/out
	$(PY) bench/haar.py --out bench/out
	$(PY) bench/library.py --out bench/out
	$(PY) bench/specular.py --out bench/out
	$(PY) bench/specular_bands.py --out bench/out
	$(PY) bench/frames.py --out bench/out
	$(PY) bench/transfer.py --out bench/out
	$(PY) bench/texels.py --out bench/out
	$(PY) bench/shadows.py --out bench/out
	$(PY) bench/eevee.py --out bench/out
	$(PY) bench/materials.py --out bench/out
	cp bench/out/specular_bands.png bench/out/specular_bands.svg docs/ && cp bench/out/specular_bands.md docs/specular.md
	cp bench/out/transfer.png bench/out/shadows.png bench/out/shadows_sun.png bench/out/shadows.md bench/out/texels.md docs/
	cp bench/out/eevee.png bench/out/eevee_spheres.png bench/out/eevee.md docs/
	cp bench/out/materials.png bench/out/materials_chart.png bench/out/materials.md docs/

zip: $(VENV)/.installed wheels/.fetched  ## one zip per platform, built and validated by Blender's own tool
	$(BLENDER_EXT) validate .
	@mkdir -p build
	$(BLENDER_EXT) build --split-platforms --source-dir . --output-dir build

REPO ?= build/repo
repo: $(VENV)/.installed wheels/.fetched  ## a static extension repository in REPO: the platform zips, index.json and index.html
	$(BLENDER_EXT) validate .
	@rm -rf $(REPO) && mkdir -p $(REPO)
	$(BLENDER_EXT) build --split-platforms --source-dir . --output-dir $(REPO)
	$(BLENDER_EXT) server-generate --repo-dir $(REPO) --html

clean:
	rm -rf build demo bench/out wheels .pytest_cache tests/consumers/node_modules
