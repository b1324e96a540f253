"""RL records: recorded spaces, Monitor log segments of resumed runs, the episode clock."""

import csv
import json

import numpy as np
import pytest
from gymnasium import spaces

from agents.rl.records import (
    episode_clock,
    model_counters,
    monitor_stem,
    run_checkpoints,
    seconds_at,
    space_from_json,
    space_to_json,
    trim_monitor_logs,
)


def _write_log(folder, stem, episodes):
    """A Monitor log as SB3 writes it: a JSON header line, then ``r,l,t`` per episode."""
    path = folder / f"{stem}.monitor.csv"
    with path.open("w", newline="") as handle:
        handle.write('#{"t_start": 0.0, "env_id": "VRGrasp-v0"}\n')
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(["r", "l", "t"])
        writer.writerows(episodes)
    return path


def _rows(path):
    with path.open() as handle:
        header = handle.readline()
        return header, [(float(r["r"]), int(r["l"]), float(r["t"])) for r in csv.DictReader(handle)]


@pytest.fixture
def monitor(tmp_path):
    folder = tmp_path / "run" / "monitor"
    folder.mkdir(parents=True)
    return folder


def test_monitor_stem_names_the_first_segment_as_sb3_does():
    assert monitor_stem(0) == "0"
    assert monitor_stem(3, 0) == "3"
    assert monitor_stem(1, 20096) == "1.from20096"


def test_trim_keeps_what_each_env_had_finished_at_the_checkpoint(monitor):
    # Two envs stepped together: at 6 timesteps each had taken 3 steps.
    first = _write_log(monitor, "0", [(1, 1, 0.5), (0, 1, 1.0), (1, 1, 1.5), (0, 1, 2.0)])
    second = _write_log(monitor, "1", [(0, 2, 0.7), (1, 2, 1.6)])  # two-step episodes
    later = _write_log(monitor, monitor_stem(0, 6), [(1, 1, 0.1)])  # a resume from 6
    trim_monitor_logs(monitor, n_envs=2, timesteps=6)
    header, rows = _rows(first)
    assert header.startswith('#{"t_start"') and rows == [(1, 1, 0.5), (0, 1, 1.0), (1, 1, 1.5)]
    assert _rows(second)[1] == [(0, 2, 0.7)]  # its second episode ended at step 4
    assert not later.exists()  # about to be played again


def test_trim_spends_each_env_s_steps_over_its_segments_in_order(monitor):
    _write_log(monitor, "0", [(1, 1, 0.5), (1, 1, 1.0)])
    resumed = _write_log(monitor, monitor_stem(0, 2), [(0, 1, 0.2), (1, 1, 0.4), (1, 1, 0.6)])
    trim_monitor_logs(monitor, n_envs=1, timesteps=3)
    assert _rows(resumed)[1] == [(0, 1, 0.2)]
    trim_monitor_logs(monitor.parent / "missing", n_envs=1, timesteps=3)  # no logs: nothing to do


def test_episode_clock_runs_segments_one_after_another(monitor):
    _write_log(monitor, "0", [(1, 1, 1.0), (1, 1, 3.0)])
    _write_log(monitor, "1", [(1, 1, 2.0), (0, 1, 4.0)])
    _write_log(monitor, monitor_stem(0, 4), [(1, 1, 0.5)])
    _write_log(monitor, monitor_stem(1, 4), [(1, 1, 1.5)])
    (monitor / "notes.monitor.csv").write_text("not a Monitor log of ours\n")
    clock = episode_clock(monitor.parent)
    np.testing.assert_array_equal(clock, [1.0, 2.0, 3.0, 4.0, 4.5, 5.5])


def test_episode_clock_of_a_run_without_logs_is_empty(tmp_path):
    clock = episode_clock(tmp_path)
    assert clock.shape == (0,) and clock.dtype == np.float64


def _assert_same_box(a, b):
    assert a.shape == b.shape and a.dtype == b.dtype
    np.testing.assert_array_equal(a.low, b.low)
    np.testing.assert_array_equal(a.high, b.high)


def test_a_per_channel_bound_is_recorded_once_per_channel():
    high = np.broadcast_to(np.array([0.32, 1.0, 1.0], np.float32), (64, 64, 3))
    heightmap = spaces.Box(np.zeros((64, 64, 3), np.float32), high, dtype=np.float32)
    recorded = space_to_json(heightmap)
    assert recorded["low"] == 0.0
    assert np.asarray(recorded["high"]).shape == (1, 1, 3)
    assert len(json.dumps(recorded)) < 200  # not 12,288 numbers
    _assert_same_box(space_from_json(recorded), heightmap)


@pytest.mark.parametrize(
    "box",
    [
        spaces.Box(-np.inf, np.inf, (3, 4), np.float32),
        spaces.Box(np.array([[0, 1], [0, 1], [0, 2]], np.float32), 5.0, dtype=np.float32),
        spaces.Box(np.array([-1.0, -2.0, 0.0]), np.array([1.0, np.inf, 3.0]), dtype=np.float64),
        spaces.Box(0, 255, (8, 8, 3), np.uint8),
    ],
)
def test_recorded_boxes_come_back_as_they_were(box):
    recorded = json.loads(json.dumps(space_to_json(box)))  # through JSON text
    _assert_same_box(space_from_json(recorded), box)


def test_records_with_flat_bounds_are_still_read():
    # As records written before bounds were reduced hold them: every value, flat.
    box = spaces.Box(0.0, np.arange(12, dtype=np.float32).reshape(2, 2, 3) + 1, dtype=np.float32)
    flat = {**space_to_json(box), "high": [float(v) for v in box.high.ravel()]}
    _assert_same_box(space_from_json(flat), box)
    with pytest.raises(ValueError, match="not a recorded space"):
        space_from_json({**flat, "high": [1.0, 2.0]})


def test_run_checkpoints_lists_only_the_runs_checkpoint_files(tmp_path):
    folder = tmp_path / "checkpoints"
    folder.mkdir()
    for name in ("model_20_steps.zip", "model_5_steps.zip", "model_x_steps.zip", "notes.zip"):
        (folder / name).write_bytes(b"")
    assert [(n, p.name) for n, p in run_checkpoints(tmp_path)] == [
        (5, "model_5_steps.zip"),
        (20, "model_20_steps.zip"),
    ]
    assert run_checkpoints(tmp_path / "missing") == []


def test_model_counters_keep_non_negative_ints_only():
    data = {"num_timesteps": 64, "_n_updates": -1, "_episode_num": True, "other": 3}
    assert model_counters(data) == {"num_timesteps": 64}
    assert model_counters(["not", "a", "dict"]) == {}


def test_seconds_at_reads_the_clock_at_an_episode_count():
    clock = np.array([1.0, 2.5, 4.0])
    assert seconds_at(clock, 2) == 2.5
    assert seconds_at(clock, 10) == 4.0  # past the logs' end: the last episode
    assert seconds_at(clock, 0) is None and seconds_at(np.zeros(0), 3) is None
