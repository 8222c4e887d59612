# jaxplan: `make train` and `make test` set everything up on a fresh machine. Study steps run from their folders
# under studies/ (each has its own Makefile and README).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
RUN ?= runs/quickstart

.PHONY: install test lint train evaluate readme bench-env bench-profile bench-train bench-update bench-threshold bench-scaling \
	bench-compat bench-sensing bench-suite clean

install: $(STAMP)

# The CPU wheel of jax is what PyPI serves by default; nothing here pulls CUDA.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# One pytest worker per core: compiling dominates the suite, and XLA compiles each program on one thread.
# --dist loadgroup keeps the tests that share one tiny finished run on one worker, which builds it once.
test: $(STAMP)
	$(PY) -m pytest -n auto --dist loadgroup

lint: $(STAMP)
	$(PY) -m ruff check jaxplan tests benchmarks studies examples

# The first run: PQN on crossing, a few minutes on two CPU cores (README, "Quickstart"); --overwrite replaces an
# earlier quickstart run in the same folder.
train: $(STAMP)
	$(PY) -m jaxplan.train --preset quickstart --run-dir $(RUN) --overwrite

# The run of `make train` (or RUN=folder) against the avoiding planners on validation episodes, with two GIFs each.
evaluate: $(STAMP)
	$(PY) -m jaxplan.evaluate --policy $(RUN) --policy velocity_obstacle --policy dynamic_window \
		--scenarios crossing,circle_crossing --episodes 200 --video 2 --out results/$(notdir $(RUN))

# Rewrite the generated blocks of the README, docs and study READMEs from the committed records (a test checks them).
readme: $(STAMP)
	$(PY) -m studies.report

bench-env: $(STAMP)
	$(PY) benchmarks/env_throughput.py

# Where each learner's time goes: every phase of an env step as its own compiled program, against the whole.
bench-profile: $(STAMP)
	$(PY) benchmarks/learner_profile.py

# The PyTorch baseline is optional: without torch the benchmark skips that comparison.
bench-train: $(STAMP)
	$(PY) -m pip install --quiet torch==2.13.0 || echo "torch not installed: skipping the PyTorch baseline"
	$(PY) benchmarks/train_throughput.py

# The Q-network's update and acting forward, each JAX implementation against PyTorch float32 and bfloat16.
bench-update: $(STAMP)
	$(PY) -m pip install --quiet torch==2.13.0 || echo "torch not installed: skipping the PyTorch rows"
	$(PY) benchmarks/update_throughput.py

# Time to a greedy success rate on crossing's validation episodes: the DQN and PQN presets, SB3 DQN and a PyTorch PQN.
bench-threshold: $(STAMP)
	$(PY) -m pip install --quiet stable-baselines3==2.9.2 torch==2.13.0 || echo "torch not installed: skipping the PyTorch learners"
	$(PY) benchmarks/time_to_threshold.py

# Throughput against the device count (forced host devices on a CPU-only machine; --real on accelerators).
bench-scaling: $(STAMP)
	$(PY) benchmarks/scaling.py

# Short runs through each adapter: jaxplan's trainer on gymnax's CartPole, rejax's PPO and SB3's PPO on jaxplan.
bench-compat: $(STAMP)
	$(PY) -m pip install --quiet rejax==0.1.3 stable-baselines3==2.9.2 torch==2.13.0
	$(PY) benchmarks/compat_runs.py

# What noisy sensing costs an env step: the detector and the tracker against true state.
bench-sensing: $(STAMP)
	$(PY) benchmarks/sensing_cost.py

# The suite's size and time from a fresh clone of HEAD, as CI runs it.
bench-suite: $(STAMP)
	$(PY) benchmarks/suite_time.py

clean:
	rm -rf $(VENV) *.egg-info
