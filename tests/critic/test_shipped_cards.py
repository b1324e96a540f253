"""critic.SHIPPED: the shipped names with their cards, and the recommended critic load() loads."""

import subprocess
import sys

import pytest

import critic
from critic.api import read_card, weights_dir
from critic.shipped import ShippedCritics


def test_shipped_maps_each_name_to_its_card():
    assert list(critic.SHIPPED) == ["geometry-aware", "baseline", "geometry-aware-refined"]
    assert len(critic.SHIPPED) == 3 and "baseline" in critic.SHIPPED
    assert "generalist" not in critic.SHIPPED and 3 not in critic.SHIPPED
    for name, card in critic.SHIPPED.items():
        assert card == read_card(weights_dir() / f"{name}.pt")
        assert name.startswith(card["kind"]) and len(card["sha256"]) == 64
    refined = critic.SHIPPED["geometry-aware-refined"]
    assert refined["recipe"]["make"] == "make critic-refined"
    assert refined["metrics"]["novel_objects_accuracy_by_group"]["novel"] == pytest.approx(77.0)
    with pytest.raises(KeyError, match="shipped: geometry-aware, baseline"):
        critic.SHIPPED["geometry-awre"]


def test_load_with_no_name_loads_the_recommended_critic():
    assert critic.RECOMMENDED == "geometry-aware-refined" == critic.SHIPPED.recommended
    default, named = critic.load(), critic.load("geometry-aware-refined")
    assert default.meta["path"] == named.meta["path"]
    assert default.meta["path"].endswith("geometry-aware-refined.pt")
    assert default.metrics == critic.SHIPPED["geometry-aware-refined"]["metrics"]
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
