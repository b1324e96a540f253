"""The experiments wing is consistent: its records, its index, its map of moved paths, its make."""

import fnmatch
import json
import pathlib
import re
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXPERIMENTS = ROOT / "experiments"
RECORDS = EXPERIMENTS / "records"

ABSOLUTE = re.compile(r"(?<![\w.\-/~])/(?:work|home|tmp|root|Users|mnt|private|var/folders)/")


def _records():
    return sorted(RECORDS.glob("*.json"))


def test_every_record_is_json_with_no_machine_path():
    assert len(_records()) >= 70
    for path in _records():
        text = path.read_text()
        json.loads(text)
        assert not ABSOLUTE.search(text), f"{path.name} records an absolute path"


def test_the_index_names_every_record_and_every_study_script():
    index = (EXPERIMENTS / "README.md").read_text()
    named = set(re.findall(r"([\w.*-]+\.json)", index))
    for path in _records():
        assert any(fnmatch.fnmatch(path.name, pattern) for pattern in named), (
            f"experiments/README.md names no record or pattern matching {path.name}"
        )
    for script in EXPERIMENTS.glob("*.py"):
        assert f"experiments/{script.name}" in index, f"the index has no command for {script.name}"


def _moved_table(kind):
    text = (EXPERIMENTS / "MOVED.md").read_text()
    rows = re.findall(r"^\| `([^`]+)` \| `([^`]+)` \|$", text, flags=re.M)
    return [(old, new) for old, new in rows if old.endswith(kind)]


def test_moved_md_maps_every_move_and_nothing_is_left_behind():
    """Every move MOVED.md lists happened; studies added since are not moves and may be more."""
    records = _moved_table(".json")
    assert {new for _, new in records} <= {f"experiments/records/{p.name}" for p in _records()}, (
        "MOVED.md lists a record experiments/records does not hold"
    )
    scripts = _moved_table(".py")
    assert {new for _, new in scripts} <= {
        f"experiments/{p.name}" for p in EXPERIMENTS.glob("*.py")
    }
    for old, new in records + scripts:
        assert (ROOT / new).is_file() and not (ROOT / old).exists(), (old, new)
    kept = re.findall(
        r"^- `(docs/benchmarks/[\w-]+\.json)`$", (EXPERIMENTS / "MOVED.md").read_text(), re.M
    )
    assert kept and all((ROOT / path).is_file() for path in kept), (
        "a record MOVED.md's keep-list kept in docs/benchmarks/ is gone"
    )


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
@pytest.mark.parametrize(
    "target",
    [
        "critic-generalist-refined",
        "critic-generalist-cams",
        "critic-generalist-mined",
        "critic-generalist-union",
        "critic-generalist-crop",
    ],
)
def test_the_experiments_makefile_runs_from_the_root_and_names_what_exists(target):
    # A dry run (-n) from experiments/ re-invokes itself at the repository root; every script
    # a recipe runs must exist there.
    out = subprocess.run(
        ["make", "-n", "-C", str(EXPERIMENTS), target],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    assert ".venv/bin/vrgrasp" in out
    for script in re.findall(r"\b((?:benchmarks|experiments)/\w+\.py)", out):
        assert (ROOT / script).is_file(), script


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_critic_select_judges_against_the_committed_stage_2_records():
    out = subprocess.run(
        ["make", "-n", "-C", str(EXPERIMENTS), "critic-select", "CRITIC=generalist", "NAME=t"]
        + ["PAIRED=1", 'CEM={"robust_quantile": 0.25}'],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    assert "--cem '{\"robust_quantile\": 0.25}'" in out
    for script in ("experiments/proposal_ablation.py", "benchmarks/camera_grid.py"):
        assert script in out
    paired = re.findall(r"(experiments/records/paired_stage2_[\w-]+\.json)", out)
    assert len(paired) == 3 and all((ROOT / p).is_file() for p in paired)
    usage = subprocess.run(
        ["make", "-C", str(EXPERIMENTS), "critic-select"], capture_output=True, text=True
    )
    assert usage.returncode != 0 and "usage: make -C experiments critic-select" in usage.stdout
