# The two set-up commands of the README: each creates the virtual environment and installs on a fresh clone.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

## demo: the main job, a small real study (sweep, fit, report) at the smoke scale
demo: $(STAMP)
	$(BIN)/grainshear reproduce --scale smoke --out demo-out

## test: the whole test suite
test: $(STAMP)
	$(BIN)/python -m pytest -q

## bench: engine speed (writes benchmarks/engine.json)
bench: $(STAMP)
	$(BIN)/python benchmarks/engine.py --json benchmarks/engine.json

clean:
	rm -rf $(VENV) demo-out .pytest_cache
