# Two commands do all set-up on a fresh machine: `make run` (the main job) and `make test`.
PYTHON_BIN ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: setup run demo test lint format bench-env bench-agents clean

$(STAMP): pyproject.toml
	$(PYTHON_BIN) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

## the main job; until the reproduction pipeline lands it is the demo rollout
run: demo

demo: $(STAMP)
	$(PY) -m reproduce demo --out $(OUT)/demo

test: $(STAMP) lint
	$(PY) -m pytest -n 2 tests

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/hadolint Dockerfile

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

bench-env: $(STAMP)
	$(PY) -m tests.benchmarks.env

bench-agents: $(STAMP)
	$(PY) -m tests.benchmarks.agents

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .ruff_cache
