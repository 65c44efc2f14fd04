# Basis Lighting: make demo | make test | make bench | make zip
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
BLENDER_EXT = $(PY) $$($(PY) -c "import bpy; print(bpy.utils.system_resource('SCRIPTS', path='addons_core/bl_pkg/cli'))")/blender_ext.py
FOREST = $$($(PY) -c "import bpy, os; print(os.path.join(bpy.utils.system_resource('DATAFILES', path='studiolights/world'), 'forest.exr'))")

.PHONY: demo test bench zip clean

$(VENV)/.installed: requirements.txt
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "Basis Lighting needs Python 3.11 (the bpy 5.0.1 wheel is built for it): '$(PYTHON)' was not found. Install it or run: make PYTHON=/path/to/python3.11"; exit 1; }
	@$(PYTHON) -c 'import sys; v = sys.version_info[:2]; sys.exit(0 if v == (3, 11) else "Basis Lighting needs Python 3.11 (the bpy 5.0.1 wheel is built for it); $(PYTHON) is %d.%d. Run: make PYTHON=/path/to/python3.11" % v)'
	@[ -x $(PY) ] && $(PY) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || { rm -rf $(VENV); $(PYTHON) -m venv $(VENV); }
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	@touch $@

$(VENV)/.bench: requirements-bench.txt $(VENV)/.installed
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements-bench.txt
	@touch $@

demo: $(VENV)/.installed  ## forest.exr -> demo/forest.json and an EEVEE preview demo/forest.png
	$(PY) convert.py --bands 3 --out demo --render demo/forest.png "$(FOREST)"

test: $(VENV)/.installed  ## the whole suite: core tests and tests under bpy
	$(PY) -m pytest -q tests

bench: $(VENV)/.bench  ## speed, accuracy, live update, trade-off and batch benchmarks (bench/out/)
	$(PY) bench/projection.py --out bench/out
	$(PY) bench/accuracy.py --out bench/out
	$(PY) bench/live_update.py --out bench/out
	$(PY) bench/tradeoff.py --out bench/out
	$(PY) bench/batch.py --out bench/out

zip: $(VENV)/.installed  ## the extension zip, built and validated by Blender's own tool
	$(BLENDER_EXT) validate .
	$(BLENDER_EXT) build --source-dir . --output-dir build

clean:
	rm -rf build demo bench/out .pytest_cache
