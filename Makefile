# VRGrasp: the two commands of the README's Quickstart are `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed

.PHONY: install demo test test-all bench lint assets clean critic-weights critic-eval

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

# The shipped critics' recipe: the full dataset, both training stages, export, evaluation.
# Every step resumes where a killed run stopped (about 1.5 hours on 2 cores).
VRG = $(VENV)/bin/vrgrasp
SHAPE_STEPS ?= 1500
OUTCOME_STEPS ?= 3000
critic-weights: install
	$(VRG) dataset generate --preset full --workers 2 --out data/full
	$(VRG) critic train-shape --data data/full --out runs/shape --steps $(SHAPE_STEPS)
	$(VRG) critic train-outcome --model baseline --data data/full --out runs/baseline \
		--steps $(OUTCOME_STEPS)
	$(VRG) critic train-outcome --model geometry-aware --shape runs/shape/checkpoint.pt \
		--data data/full --out runs/geometry-aware --steps $(OUTCOME_STEPS)
	$(VRG) critic export runs/baseline/best.pt --out critic/weights/baseline.pt
	$(VRG) critic export runs/geometry-aware/best.pt --out critic/weights/geometry-aware.pt
	$(MAKE) critic-eval

critic-eval: install
	$(VRG) critic evaluate --data data/full --record --out docs
	$(VRG) critic check --record

assets: install
	$(PY) -m vrgrasp.cli assets build

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache *.egg-info
