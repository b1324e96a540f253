"""RL records: Monitor log segments of resumed runs, trimming them back, the episode clock."""

import csv

import numpy as np
import pytest

from agents.rl.records import episode_clock, monitor_stem, trim_monitor_logs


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
