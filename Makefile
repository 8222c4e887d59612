# jaxplan: `make test` and `make train` set everything up on a fresh machine.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install test lint train bench-env bench-train clean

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

bench-env: $(STAMP)
	$(PY) benchmarks/env_throughput.py

# The PyTorch baseline is optional: without torch the benchmark skips that comparison.
bench-train: $(STAMP)
	$(PY) -m pip install --quiet torch==2.13.0 || echo "torch not installed: skipping the PyTorch baseline"
	$(PY) benchmarks/train_throughput.py

clean:
	rm -rf $(VENV) *.egg-info
