# jaxplan: `make test` and `make train` set everything up on a fresh machine.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install test lint train train-mixture tune-planners evaluate bench-env bench-train clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

lint: $(STAMP)
	$(PY) -m ruff check jaxplan tests benchmarks

train: $(STAMP)
	$(PY) -m jaxplan.train

# One DQN for every scenario (the comparison's): the `mixture` preset.
train-mixture: $(STAMP)
	$(PY) -m jaxplan.train --preset mixture --run-dir runs/mixture

tune-planners: $(STAMP)
	$(PY) -m jaxplan.tune_planners

# The README's comparison: every planner, and the DQN of `make train-mixture`, on 500 test episodes per scenario.
PLANNER_NAMES := reference_follower potential_field vortex_field velocity_obstacle dynamic_window
DQN_RUN ?= runs/mixture
evaluate: $(STAMP)
	$(PY) -m jaxplan.evaluate $(foreach p,$(PLANNER_NAMES),--policy $(p)) --video 2 --out results/planners
	$(PY) -m jaxplan.evaluate --policy $(DQN_RUN) --video 2 --out results/dqn
	$(PY) -m jaxplan.evaluate --compare results/dqn/results.json results/planners/results.json --out results/all

bench-env: $(STAMP)
	$(PY) benchmarks/env_throughput.py

# The PyTorch baseline is optional: without torch the benchmark skips that comparison.
bench-train: $(STAMP)
	$(PY) -m pip install --quiet torch==2.13.0 || echo "torch not installed: skipping the PyTorch baseline"
	$(PY) benchmarks/train_throughput.py

clean:
	rm -rf $(VENV) *.egg-info
