# pre-commit hooks: `pre-commit install` (and `pre-commit install --hook-type pre-push` for the fast tests).
# All hooks are local and run the tools of the active environment (`pip install -e ".[test,lint]"`), so they
# need no network and run the same versions as `make lint` and CI.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: python -m ruff check --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: ruff-format
        name: ruff format
        entry: python -m ruff format --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: mypy
        name: mypy (public API, as pyproject.toml sets it)
        entry: python -m mypy
        language: system
        types: [python]
        pass_filenames: false
      - id: test-fast
        name: fast test tier (make test-fast)
        entry: python -m pytest -q -m "not slow"
        language: system
        pass_filenames: false
        always_run: true
        stages: [pre-push]
