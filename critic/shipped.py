"""The shipped critics' room: their names, their cards, and which one to use when (no torch).

    import critic
    critic.RECOMMENDED                       # "geometry-aware-refined": what critic.load() loads
    list(critic.SHIPPED)                     # the names
    critic.SHIPPED["geometry-aware"]         # its card: recipe, gripper, camera, metrics

Which to use when:

- ``"geometry-aware-refined"`` (`RECOMMENDED`): to plan grasps, with CEM
  (``agents.planners.build("cem-geometry-aware-refined")``) or any search that picks the poses a
  critic rates highest. It was fine-tuned on the poses CEM itself picked and the simulator
  labelled (``make critic-refined``), so it is the one least fooled by a planner; it holds the
  most grasps on the novel tableware objects (docs/grasp_success.md), though it is 1-2 points
  below ``"geometry-aware"`` on the dataset's Tables I/II.
- ``"geometry-aware"``: the paper's critic. For dataset accuracy (Tables I/II), shape
  prediction (`GraspCritic.predict_shape`), and wherever recorded figures were made with it:
  the critic reward (``VRGraspCritic-v0``, ``agents.rl.RLConfig.critic``), mining rounds, the
  throughput benchmarks. Name it explicitly there; ``critic.load()`` no longer means it.
- ``"baseline"``: the paper's baseline (image and pose, no shape): the fastest scorer, for
  comparisons and for scoring very many poses.
- Objects unlike tableware (your own, pybullet_data's, Kuka's): every shipped critic learned
  tableware only and loses to the antipodal heuristic there (``agents.planners.build(
  "antipodal")``); prefer it until a generalist critic ships (docs/own_objects.md).

A card is the JSON file beside the weights (``critic/weights/<name>.json``, written by
`critic.api.export_weights` and `critic.api.record_metrics`), read afresh on every access.
"""

from __future__ import annotations

import json
import os
import pathlib
from collections.abc import Iterator, Mapping

__all__ = ["RECOMMENDED", "SHIPPED", "ShippedCritics", "card_path", "read_card", "weights_dir"]


def weights_dir() -> pathlib.Path:
    """The folder of the shipped weights (``critic/weights``)."""
    return pathlib.Path(__file__).resolve().parent / "weights"


def card_path(weights: str | os.PathLike) -> pathlib.Path:
    """Where a weights file's JSON card is: beside it, ``<name>.json``."""
    return pathlib.Path(weights).with_suffix(".json")


def read_card(weights: str | os.PathLike) -> dict | None:
    """The JSON card beside a weights file, or None if it has none.

    Raises:
        ValueError: if the card is not valid JSON.
    """
    path = card_path(weights)
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"the card {path} is not valid JSON: {err}") from err


class ShippedCritics(Mapping[str, dict]):
    """The shipped critics as a read-only mapping: name -> its card (a dict).

    Iterating gives the names in order; ``name in SHIPPED`` asks whether a name is shipped;
    ``SHIPPED[name]`` reads its card (`read_card` of its weights).

    Args:
        names: The shipped names, in order.
        recommended: The one `critic.load` loads by default (one of `names`).
    """

    def __init__(self, names: tuple[str, ...], recommended: str) -> None:
        if recommended not in names:
            raise ValueError(f"the recommended critic {recommended!r} is not one of {names}")
        self._names = tuple(names)
        self.recommended = recommended

    def __getitem__(self, name: str) -> dict:
        """The card of shipped critic ``name``.

        Raises:
            KeyError: if ``name`` is not shipped, listing the names.
            FileNotFoundError: if its card is missing (a broken installation).
            ValueError: if the card is not valid JSON.
        """
        if name not in self._names:
            raise KeyError(f"no shipped critic {name!r}; shipped: {', '.join(self._names)}")
        weights = weights_dir() / f"{name}.pt"
        card = read_card(weights)
        if card is None:
            raise FileNotFoundError(
                f"the card of shipped critic {name!r} is missing: {card_path(weights)}"
            )
        return card

    def __contains__(self, name: object) -> bool:
        return name in self._names

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __repr__(self) -> str:
        return f"ShippedCritics({self._names!r}, recommended={self.recommended!r})"


RECOMMENDED = "geometry-aware-refined"
"""The critic `critic.load` loads when given no name: the best at planning (see above)."""
SHIPPED = ShippedCritics(("geometry-aware", "baseline", "geometry-aware-refined"), RECOMMENDED)
"""The critics shipped with the package: name -> card (see the module docstring for which to
use when)."""
