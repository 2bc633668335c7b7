# The two quick-start commands: `make run` and `make test`. Both create .venv when missing.
# `make test` is what CI runs: ruff, the test suite, then the installed-wheel check.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench table1 pretrained clean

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

# Table I: the 72 baseline evaluations, then 144 trainings (recipe=paper with IPPO and MAPPO,
# tree_residual_ippo_v1, tree_residual_mappo_v1; x 12 configurations x 3 seeds, 2 at a time,
# one core each, seed by seed), then the report.
# Resumable: run it again and it goes on where it stopped (experiments/table1.sh).
table1: $(STAMP)
	bash experiments/table1.sh

# The policy shipped in the package, trained again from nothing and written to
# covrl/data/pretrained.pt (experiments/pretrained.sh; about 30 minutes on 2 cores; student_ppo_v1).
pretrained: $(STAMP)
	bash experiments/pretrained.sh

clean:
	rm -rf $(VENV) outputs multirun runs
