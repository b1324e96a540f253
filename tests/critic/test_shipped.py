"""The shipped weights: present, small, and as accurate as their cards say on the check set."""

import pytest

import critic
from critic.api import SHIPPED, read_card, weights_dir
from critic.evaluate import check_accuracy, make_check_set

TOLERANCE = 0.5  # percentage points; the set and the scoring are deterministic on one platform


@pytest.fixture(scope="module")
def check_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("check") / "ds"
    return root, make_check_set(root, workers=2)


def test_shipped_weights_are_small_and_carry_their_recipe():
    total = 0
    for name in SHIPPED:
        path = weights_dir() / f"{name}.pt"
        card = read_card(path)
        total += path.stat().st_size
        assert card["kind"] in ("baseline", "geometry-aware")  # refined, generalist: geometry-aware
        assert card["recipe"]["make"] in (
            "make critic-weights",
            "make critic-refined",
            "make critic-generalist",
        )
        assert len(card["data_digest"]) == 64
        groups = card["metrics"]["novel_objects_accuracy_by_group"]
        assert set(groups) == {"seen", "novel"}
    assert total < 35e6  # four critics: 3.4 MB baseline, 9.0 MB each geometry-aware one


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_weights_reach_their_recorded_accuracy(check_set, name):
    root, digest = check_set
    c = critic.load(name)
    recorded = c.metrics["check"]
    assert recorded["digest"] == digest  # the same evaluation set as when it was recorded
    assert check_accuracy(c, root) == pytest.approx(recorded["accuracy"], abs=TOLERANCE)
