"""The experiments wing's scripts, loaded as modules, and where its records live."""

import importlib.util
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXPERIMENTS = ROOT / "experiments"
RECORDS = EXPERIMENTS / "records"


def load_experiment(name: str):
    """experiments/<name>.py as a module (it puts benchmarks/ on sys.path for its helpers)."""
    path = EXPERIMENTS / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"experiment_{name}", path)
    module = importlib.util.module_from_spec(spec)
    before = list(sys.path)
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path[:] = before  # the helpers stay imported; the path is as it was
    return module


@pytest.fixture
def experiment():
    """A loader: ``experiment("selection_rule")`` is experiments/selection_rule.py's module."""
    return load_experiment


@pytest.fixture
def records() -> pathlib.Path:
    """experiments/records/, the studies' committed JSONs."""
    return RECORDS
