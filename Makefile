# Two commands do all set-up on a fresh machine: `make run` (the main job) and `make test`.
PYTHON_BIN ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out

JOBS ?= 2
RESULTS ?= results

.PHONY: setup run quick reproduce figures verify-results demo test lint format bench bench-env bench-agents bench-loop bench-ops docker-check clean

$(STAMP): pyproject.toml constraints.txt constraints-cuda.txt
	$(PYTHON_BIN) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -c constraints-cuda.txt -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

## the main job: the whole protocol (2 experiments x 2 methods x 10 seeds, resumable),
## then every figure, table and verdict in $(RESULTS)/
run: $(STAMP)
	$(VENV)/bin/reproduce-all --jobs $(JOBS) --results $(RESULTS)

## the same pipeline shrunk to minutes, into out/quick (a smoke check, not a result)
quick: $(STAMP)
	$(VENV)/bin/reproduce-all --quick --jobs $(JOBS) --results $(OUT)/quick

reproduce: $(STAMP)
	$(VENV)/bin/reproduce all --jobs $(JOBS) --results $(RESULTS)

## figures and tables from existing run data, no training
## (and, where the results folder holds them, the calibration, the calibrated protocol,
## the benchmark, the robustness study and the stability-rule fit)
figures: $(STAMP)
	$(VENV)/bin/reproduce figures --results $(RESULTS)
	$(VENV)/bin/reproduce tables --results $(RESULTS)
	if [ -f $(RESULTS)/calibration/screen.csv ]; then \
		$(VENV)/bin/reproduce calibrate table --results $(RESULTS); fi
	if [ -d $(RESULTS)/calibrated/runs ]; then \
		$(VENV)/bin/reproduce calibrate report --results $(RESULTS); fi
	if [ -d $(RESULTS)/benchmark ]; then \
		$(VENV)/bin/reproduce benchmark report --results $(RESULTS); fi
	if [ -d $(RESULTS)/robustness ]; then \
		$(VENV)/bin/reproduce robustness report --results $(RESULTS); fi
	if [ -f $(RESULTS)/stability/PREREGISTRATION.md ]; then \
		$(VENV)/bin/reproduce stability report --results $(RESULTS); fi
	$(VENV)/bin/reproduce compare --results $(RESULTS)
	$(VENV)/bin/reproduce render --results $(RESULTS)

## regenerate from the committed run logs and fail if any table or the verdicts changed
verify-results: figures
	git diff --exit-code --stat -- $(RESULTS)/tables $(RESULTS)/README.md \
		$(RESULTS)/calibration $(RESULTS)/calibrated $(RESULTS)/benchmark $(RESULTS)/robustness \
		$(RESULTS)/stability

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

bench: $(STAMP)
	$(PY) -m tests.benchmarks.speed

bench-env: $(STAMP)
	$(PY) -m tests.benchmarks.env

bench-agents: $(STAMP)
	$(PY) -m tests.benchmarks.agents

## where a training run's time goes, phase by phase
bench-loop: $(STAMP)
	$(PY) -m tests.benchmarks.loop

## one learn round, op by op and matmul shape by shape (ms and GFLOP/s)
bench-ops: $(STAMP)
	$(PY) -m tests.benchmarks.learn_ops

## build the image and run the quick pipeline in a container (starts dockerd if needed;
## builds a local Debian base with debootstrap unless BASE=<image> is given)
docker-check:
	bash tests/docker_check.sh

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .ruff_cache
