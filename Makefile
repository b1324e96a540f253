# VRGrasp: the two commands of the README's Quickstart are `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed

.PHONY: install demo test test-all bench lint assets clean critic-weights critic-eval \
	critic-frozen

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
# Every step resumes where a killed run stopped (about 1.5 hours on 2 cores: 42 min of data,
# 11 min shape, 11 min baseline, 16 min geometry-aware, 6 min evaluation). The shipped
# geometry-aware critic fine-tunes the shape network (it beat the frozen one on the held-out
# training objects: 79.8 vs 78.7 % balanced validation accuracy).
VRG = $(VENV)/bin/vrgrasp
SHAPE_STEPS ?= 1500
BASELINE_STEPS ?= 12000
GA_STEPS ?= 4000
critic-weights: install
	$(VRG) dataset generate --preset full --workers 2 --out data/full
	$(VRG) critic train-shape --data data/full --out runs/shape --steps $(SHAPE_STEPS)
	$(VRG) critic train-outcome --model baseline --data data/full --out runs/baseline \
		--steps $(BASELINE_STEPS)
	$(VRG) critic train-outcome --model geometry-aware --shape runs/shape/checkpoint.pt \
		--fine-tune --data data/full --out runs/geometry-aware-finetune --steps $(GA_STEPS)
	$(VRG) critic export runs/baseline/best.pt --out critic/weights/baseline.pt
	$(VRG) critic export runs/geometry-aware-finetune/best.pt \
		--out critic/weights/geometry-aware.pt
	$(MAKE) critic-eval

# The ablation the README reports: the geometry-aware network with the shape network frozen.
critic-frozen: install
	$(VRG) critic train-outcome --model geometry-aware --shape runs/shape/checkpoint.pt \
		--data data/full --out runs/geometry-aware --steps 6000

critic-eval: install
	$(VRG) critic evaluate --data data/full --record --out docs
	$(VRG) critic check --record

assets: install
	$(PY) -m vrgrasp.cli assets build

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache *.egg-info
