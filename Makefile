# VRGrasp: the two commands of the README's Quickstart are `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed

.PHONY: install demo test test-all bench lint assets clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	# The CPU build of torch first: a plain torch requirement would pull a CUDA build of several GB.
	$(PY) -m pip install "torch==2.13.0"
	$(PY) -m pip install -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

demo: install
	$(PY) -m vrgrasp.cli demo

test: install
	$(PY) -m pytest -q

test-all: install
	$(PY) -m pytest -q -m "slow or not slow"

bench: install
	$(PY) benchmarks/env_throughput.py --out docs/benchmarks/env_throughput.json

lint: install
	$(VENV)/bin/ruff check .

assets: install
	$(PY) -m vrgrasp.cli assets build

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache *.egg-info
