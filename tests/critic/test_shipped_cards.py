"""critic.SHIPPED: the shipped names with their cards, and the recommended critic load() loads."""

import subprocess
import sys

import pytest

import critic
from critic.api import read_card, scoring_aim, weights_dir
from critic.shipped import ShippedCritics


def test_shipped_maps_each_name_to_its_card():
    names = ["geometry-aware", "baseline", "geometry-aware-refined", "generalist"]
    assert list(critic.SHIPPED) == names
    assert len(critic.SHIPPED) == 4 and "generalist" in critic.SHIPPED
    assert "geometry-aware-generalist" not in critic.SHIPPED and 3 not in critic.SHIPPED
    for name, card in critic.SHIPPED.items():
        assert card == read_card(weights_dir() / f"{name}.pt")
        assert card["kind"] in ("baseline", "geometry-aware") and len(card["sha256"]) == 64
    refined = critic.SHIPPED["geometry-aware-refined"]
    assert refined["recipe"]["make"] == "make critic-refined"
    assert refined["metrics"]["novel_objects_accuracy_by_group"]["novel"] == pytest.approx(77.0)
    with pytest.raises(KeyError, match="shipped: geometry-aware, baseline"):
        critic.SHIPPED["geometry-awre"]


def test_shipped_critics_score_with_the_auto_aim():
    for name in critic.SHIPPED:
        assert critic.load(name).aim == "auto"  # trained on views aimed like their camera
    assert scoring_aim({"train_config": {"aim": "view"}}) == "auto"
    assert scoring_aim({}) == "auto"  # cards from before the aim was recorded
    assert scoring_aim({"train_config": {"aim": "content"}}) == "content"


def test_load_with_no_name_loads_the_recommended_critic():
    assert critic.RECOMMENDED == "generalist" == critic.SHIPPED.recommended
    default, named = critic.load(), critic.load("generalist")
    assert default.meta["path"] == named.meta["path"]
    assert default.meta["path"].endswith("generalist.pt")
    assert default.metrics == critic.SHIPPED["generalist"]["metrics"]
    generalist = critic.SHIPPED["generalist"]
    assert generalist["recipe"]["make"] == "make critic-generalist"
    assert generalist["metrics"]["diverse_test_accuracy"]["objects"] == 162
    by_elevation = generalist["metrics"]["novel_objects_accuracy_by_elevation"]
    assert min(by_elevation.values()) >= 79.0  # issue 13's floor at every elevation
    assert critic.load("geometry-aware").meta["path"].endswith("geometry-aware.pt")


def test_names_and_cards_need_no_torch():
    code = (
        "import sys, critic; critic.SHIPPED['baseline']; critic.RECOMMENDED; "
        "assert 'torch' not in sys.modules, 'torch imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_recommendation_must_be_shipped():
    with pytest.raises(ValueError, match="not one of"):
        ShippedCritics(("a", "b"), "c")
