# The two set-up commands of the README (make demo, make test) each create the virtual environment and install
# on a fresh clone. To use an interpreter that already has the package and the test/lint extras installed,
# name it: `make test-fast PYTHON=/path/to/venv/bin/python` (then nothing is installed).
PY ?= python3
VENV ?= .venv
STAMP := $(VENV)/.installed
PYTHON ?= $(VENV)/bin/python
DOCS_STAMP := $(VENV)/.installed-docs
ifeq ($(PYTHON),$(VENV)/bin/python)
DEPS := $(STAMP)
DOCS_DEPS := $(DOCS_STAMP)
else
DEPS :=
DOCS_DEPS :=
endif
SOURCES := grainshear tests benchmarks

.PHONY: demo lint typecheck format test test-fast test-slurm bench docs docs-strict docs-check clean

$(STAMP): pyproject.toml
	@echo "installing grainshear and its test and lint tools into $(VENV) (once; a few minutes)"
	@test -x $(VENV)/bin/python || $(PY) -m venv $(VENV)
	@PIP_DISABLE_PIP_VERSION_CHECK=1 $(VENV)/bin/python -m pip install --quiet --upgrade pip
	@PIP_DISABLE_PIP_VERSION_CHECK=1 $(VENV)/bin/python -m pip install --quiet -e ".[test,lint]"
	@touch $(STAMP)
	@echo "installed: $(VENV)/bin/grainshear"

$(DOCS_STAMP): $(STAMP)
	$(VENV)/bin/python -m pip install --quiet -e ".[docs]"
	touch $(DOCS_STAMP)

## demo: the main job, a small real study (sweep, fit, report) at the smoke scale; it prints its own progress
demo: $(DEPS)
	@echo "grainshear reproduce --scale smoke --out demo-out: the smoke-scale study (sweeps, fits, report)"
	@$(dir $(PYTHON))grainshear reproduce --scale smoke --out demo-out

## lint: ruff (rules and format, as pyproject.toml sets them) and the type check; changes nothing
lint: $(DEPS)
	$(PYTHON) -m ruff check $(SOURCES)
	$(PYTHON) -m ruff format --check $(SOURCES)
	$(PYTHON) -m mypy

## typecheck: mypy on the public API (the modules listed in pyproject.toml's [tool.mypy] files)
typecheck: $(DEPS)
	$(PYTHON) -m mypy

## format: apply ruff's safe fixes and the formatter
format: $(DEPS)
	$(PYTHON) -m ruff check --fix $(SOURCES)
	$(PYTHON) -m ruff format $(SOURCES)

## test-fast: the fast tier (every test not marked slow) and the docstring examples, a few minutes
test-fast: $(DEPS)
	$(PYTHON) -m pytest -q -m "not slow"

## test: the whole test suite, slow tier and docstring examples included, a file per worker process (up to 4,
## one per core: pytest-xdist), the 25 slowest tests listed at the end
test: $(DEPS)
	$(PYTHON) -m pytest -q -n auto --maxprocesses 4 --dist loadfile --durations 25

## test-slurm: the Slurm tests alone, on a one-node Slurm that tests/slurm/start-slurm.sh starts (as root; Debian:
## apt-get install slurm-wlm munge); they skip, saying why, without it; about 90 s
test-slurm: $(DEPS)
	$(PYTHON) -m pytest -q -rs -s tests/sweep/test_slurm.py

## bench: engine speed (writes benchmarks/engine.json)
bench: $(DEPS)
	$(PYTHON) benchmarks/engine.py --json benchmarks/engine.json

## docs: the docs site, docs/_build/html/index.html (installs the docs extra into .venv first): the pages, the
## tutorials executed (cached: a notebook runs again only when it changed), and the API, study-file and CLI
## references generated from the package; a few minutes on 2 cores
docs: $(DOCS_DEPS)
	$(PYTHON) -m sphinx -b html -q $(SPHINXOPTS) docs/site docs/_build/html
	@echo "built docs/_build/html/index.html"

## docs-strict: what CI builds: from scratch, every warning an error (a broken cross-reference, a docstring
## reStructuredText cannot read, a notebook cell that raises)
docs-strict: $(DOCS_DEPS)
	rm -rf docs/_build
	$(PYTHON) -m sphinx -b html -q -W --keep-going docs/site docs/_build/html
	@echo "built docs/_build/html/index.html"

## docs-check: the built site in headless Chromium (tests/docs/test_site.py; skips without Chromium) and the
## generated pages against the code (tests/docs/test_generated_pages.py; needs the docs extra)
docs-check: $(DOCS_DEPS)
	$(PYTHON) -m pytest -q -rs tests/docs/test_site.py tests/docs/test_generated_pages.py

clean:
	rm -rf $(VENV) demo-out .pytest_cache .mypy_cache .ruff_cache docs/_build
