# The two quick-start commands: `make run` and `make test`. Both create .venv when missing.
# `make test` is what CI runs: ruff, the test suite, then the installed-wheel check.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench table1 clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/covrl-train

test: $(STAMP)
	$(BIN)/ruff check covrl tests benchmarks experiments
	$(BIN)/python -m pytest -q
	bash .ci/wheel_check

bench: $(STAMP)
	$(BIN)/python benchmarks/env_throughput.py
	$(BIN)/python benchmarks/train_speed.py

# Table I: 24 trainings (2 at a time, one core each), the 36 baseline evaluations, the report.
table1: $(STAMP)
	$(BIN)/covrl-train -m experiment=table1 hydra/launcher=local threads=1
	$(BIN)/covrl-baseline -m baseline=random,lawnmower,greedy \
		env.n_agents=2,4,6 env.sensing_radius=5.0,7.0 env.comm_range=5.0,15.0 threads=1 \
		hydra.sweep.dir=multirun/baselines
	$(BIN)/covrl-report multirun/table1 multirun/baselines --out docs/results

clean:
	rm -rf $(VENV) outputs multirun runs
