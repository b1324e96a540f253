"""The shipped critics' room: their names, their cards, and which one to use when (no torch).

    import critic
    critic.RECOMMENDED                       # "generalist": what critic.load() loads
    list(critic.SHIPPED)                     # the names
    critic.SHIPPED["geometry-aware"]         # its card: recipe, gripper, camera, metrics

Which to use when:

- ``"generalist"`` (`RECOMMENDED`): to plan grasps on any object, with CEM
  (``agents.planners.build("cem-generalist")``, or ``"cem-generalist-antipodal"`` with a fifth
  of the first round from the antipodal heuristic). It is the geometry-aware critic trained on
  the tableware and on the diverse training objects (the procedural families and Kuka's
  random_urdfs not ending in 0; ``make critic-generalist``), so it is the one that plans well
  beyond the seven tableware categories as well as on them. Every user-facing default (the
  demo, the examples, the command line) uses it.
- ``"geometry-aware-refined"``: the tableware critic fine-tuned on the poses CEM itself picked
  (``make critic-refined``, `agents.mining`): for planning on tableware only; it does not carry
  over to objects unlike tableware.
- ``"geometry-aware"``: the paper's critic, tableware only: its shape network, its Tables I/II.
  Figures recorded with it stay reproducible because the code that made them names it rather
  than `RECOMMENDED`: the critic reward (``VRGraspCritic-v0``,
  `agents.wrappers.REWARD_CRITIC`), mining (`agents.mining.MINING_CRITIC`), the Tables I/II
  report and the throughput benchmarks. ``critic.load()`` does not mean it.
- ``"baseline"``: the paper's baseline (image and pose, no shape): the fastest scorer, for
  comparisons and for scoring very many poses.

What each one measures is in its card (``SHIPPED[name]["metrics"]``, the command that
measured it included) and on the docs' results pages; the docstrings here carry no figures.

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


RECOMMENDED = "generalist"
"""The critic `critic.load` loads when given no name, and every user-facing default plans with:
the best at planning, on tableware and beyond (see the module docstring)."""
SHIPPED = ShippedCritics(
    ("geometry-aware", "baseline", "geometry-aware-refined", "generalist"), RECOMMENDED
)
"""The critics shipped with the package: name -> card (see the module docstring for which to
use when)."""
