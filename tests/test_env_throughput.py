"""benchmarks/env_throughput.py --quick runs end to end and writes the report it promises.

It runs in a subprocess: the benchmark pins its process to one CPU core, which must not
happen to the test session.
"""

import json
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

TOP_LEVEL = {
    "vrgrasp_episodes_per_s",
    "kuka_episodes_per_s",
    "ratio",
    "goal_ratio",
    "meets_goal",
    "vrgrasp_success_fraction",
    "vrgrasp_episode_ms",
    "vrgrasp_episode_reset_ms",
    "vrgrasp_episode_step_ms",
    "vrgrasp_trials_per_s",
    "vrgrasp_resets_per_s",
    "trial_ms",
    "render_ms",
    "reset_ms",
    "steps_per_trial",
    "trial_step_us",
    "held_step_us",
    "rest_step_us",
    "physics_floor_ms",
    "trial_over_floor",
    "held_step_floor_ms",
    "settle_steps_per_reset",
    "episode_physics_floor_ms",
    "episode_floor_per_s",
    "breakdown",
    "peer",
    "memory",
    "clutter",
    "render",
    "trials_per_object",
    "kuka",
    "vrgrasp",
    "machine",
    "config",
    "command",
}
POSITIVE = TOP_LEVEL - {
    "goal_ratio",
    "meets_goal",
    "breakdown",
    "peer",
    "memory",
    "clutter",
    "render",
    "trials_per_object",
    "kuka",
    "vrgrasp",
    "machine",
    "config",
    "command",
}


def _run_quick(tmp_path, *extra):
    """Run the benchmark with --quick (and `extra`); return its report and its stdout."""
    out = tmp_path / "env_throughput.json"
    argv = ["benchmarks/env_throughput.py", "--quick", "--no-progress", *extra, "--out", str(out)]
    run = subprocess.run(
        [sys.executable, *argv], cwd=ROOT, capture_output=True, text=True, timeout=300, check=True
    )
    return json.loads(out.read_text()), run.stdout


def test_env_throughput_quick_writes_and_prints_the_report(tmp_path):
    report, stdout = _run_quick(tmp_path, "--memory-passes", "0")
    assert set(report) == TOP_LEVEL
    for key in POSITIVE:
        value = report[key]
        assert isinstance(value, float) and value > 0.0, (key, value)
    assert 0.0 < report["vrgrasp_success_fraction"] <= 1.0

    # --quick's counts, recorded and obeyed.
    config = report["config"]
    assert config["quick"] and config["episodes"] == 14 and config["rounds"] == 1
    assert report["vrgrasp"]["episodes"] == 14 and report["kuka"]["episodes"] == 2
    assert report["peer"]["rounds"] == 1 and report["peer"]["vrgrasp"]["mixed"]["episodes"] == 14
    assert set(report["trials_per_object"]) == set(config["objects"])
    assert report["memory"] is None and config["memory_passes"] == 0

    # The clutter row: both sets' resets per scene, held attempts against the single trial.
    clutter = report["clutter"]
    assert set(clutter["resets"]) == {
        f"{split}/{scene}" for split in ("kuka-test", "test") for scene in ("packed", "pile")
    }
    for row in clutter["resets"].values():
        assert row["n"] == 2 and 0 < row["median_ms"] <= row["max_ms"] and row["placed_mean"] >= 1
    assert clutter["single_object_trial_ms"] == report["trial_ms"]
    for split, ratio in clutter["attempt_over_single_trial"].items():
        attempt = clutter["attempts"][split]["attempt"]
        assert ratio is None or ratio == attempt["median_ms"] / report["trial_ms"]
    assert "\nclutter: 5-object pile reset" in stdout

    # The breakdown's parts add up to the instrumented episode.
    split = report["breakdown"]
    parts = split["physics_ms"] + split["render_ms"] + split["other_ms"]
    assert abs(parts - split["episode_ms"]) < 1e-6 * split["episode_ms"]

    # stdout: the JSON (as written), then the human summary.
    text, _, summary = stdout.rpartition("\n}\n")
    assert json.loads(text + "\n}") == report
    assert summary.startswith("VRGrasp-v0: ") and "\npeer (1/median episode time" in summary


@pytest.mark.slow
def test_env_throughput_quick_measures_memory_over_every_object(tmp_path):
    report, stdout = _run_quick(tmp_path)  # --quick: one measured pass after two of warm-up
    memory = report["memory"]
    assert report["config"]["memory_passes"] == 1
    assert (
        memory["episodes"] == memory["objects"]
        and memory["warmup_episodes"] == 2 * memory["objects"]
    )
    assert memory["episode_ms_random_actions"] > 0 and memory["rss_mb"] > 0
    assert len(memory["rss_growth_mb_after_each_pass"]) == 1
    assert stdout.rstrip().splitlines()[-1].startswith("memory: ")
