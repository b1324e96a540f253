"""RL shipped room: the trained policies that come with the package, and how one is made.

Each shipped policy is a folder ``agents/rl/policies/<name>/`` holding the run's ``model.zip``
(its optimizers' states may be left out: a shipped policy acts) and ``config.json``, as
`agents.rl.train` wrote them (`load_policy` rebuilds the model from the record and reads only
tensors from the zip), and a ``card.json``: what it is, its training budget and its success
with a 95 % interval on episodes it was not chosen on. `load_policy` takes a shipped name
wherever it takes a run folder::

    from agents.rl import SHIPPED, load_policy, shipped_card
    policy = load_policy("ppo-object-centric")
    env = policy.make_env(split="test")        # the env it acts in: design, observation
    obs, _ = env.reset(seed=0)
    obs, reward, *_ = env.step(policy.act(obs))

`ship` makes one from a finished run (``vrgrasp rl ship RUN --name NAME``); the evaluation
behind its card is `agents.evaluation`'s, run by the caller.
"""

from __future__ import annotations

import json
import os
import pathlib
import re
import shutil
import zipfile
from collections.abc import Mapping
from typing import Any

from agents.rl.records import model_counters, seconds_at, step_clock
from grasp_env.files import write_json_atomic

__all__ = [
    "CARD_EPISODES",
    "CARD_EPISODE_SET",
    "CARD_FORMAT",
    "CARD_ROUNDS",
    "CARD_ROUND_SET",
    "MAX_BYTES",
    "POLICIES_DIR",
    "SHIPPED",
    "ship",
    "shipped_card",
    "shipped_path",
]

POLICIES_DIR = pathlib.Path(__file__).resolve().parent / "policies"
"""Where the shipped policies live (package data)."""
SHIPPED: tuple[str, ...] = (
    "ppo-object-centric",
    "qtopt-object-centric",
    "qtopt-top-down",
    "ppo-clutter",
)
"""The shipped policies' names: one per action design that has a policy worth shipping."""
CARD_FORMAT = "vrgrasp-rl-card"
MAX_BYTES = 5_000_000
"""A shipped policy's files may take at most 5 MB in all."""
CARD_EPISODE_SET = ("test", 252, 1)
"""A single-object policy's card: (split, episodes, seed) of its episodes."""
CARD_EPISODES = 'episode_set("{}", {}, seed={})'.format(*CARD_EPISODE_SET)
"""The card's success is measured on these: the 21 novel objects, a seed no run was chosen on."""
CARD_ROUND_SET = ("test", 20, 1000)
"""A clutter policy's card: (pool, rounds per scene type, first seed) of its rounds."""
CARD_ROUNDS = 'round_set(("packed", "pile"), "{}", {}, seed={})'.format(*CARD_ROUND_SET)
"""A clutter policy's card (`agents.clutter.round_set`): 5-object rounds of the 21 novel
objects, seeds that neither the clutter benchmark (0-99) nor validation (10,000 on) plays."""


def shipped_path(name: str) -> pathlib.Path:
    """The folder of shipped policy ``name``.

    Raises:
        ValueError: If ``name`` is not shipped, listing the names.
    """
    if name not in SHIPPED:
        raise ValueError(f"no shipped policy {name!r}; shipped: {', '.join(SHIPPED)}")
    return POLICIES_DIR / name


def shipped_card(name: str) -> dict[str, Any]:
    """The card of shipped policy ``name`` (``card.json`` as a dict)."""
    card = json.loads((shipped_path(name) / "card.json").read_text())
    if card.get("format") != CARD_FORMAT:
        raise ValueError(f"{name}'s card.json is not a {CARD_FORMAT} file")
    return card


def _timesteps(model: pathlib.Path) -> int | None:
    """The ``num_timesteps`` counter of an SB3 model zip (its ``data`` member, plain JSON)."""
    with zipfile.ZipFile(model) as archive:
        return model_counters(json.loads(archive.read("data"))).get("num_timesteps")


def _seconds_at(run: pathlib.Path, steps: int | None) -> float | None:
    """Seconds into the run at which it had taken ``steps`` env steps (Monitor logs)."""
    seconds = seconds_at(step_clock(run), steps)
    return None if seconds is None else round(seconds, 1)


def ship(
    run: str | os.PathLike,
    name: str,
    evaluation: Mapping[str, Any],
    notes: str = "",
    out_dir: str | os.PathLike = POLICIES_DIR,
    model: str | os.PathLike | None = None,
) -> pathlib.Path:
    """Copy a run's model (without its optimizer states) and record into a folder with its card.

    Args:
        run: The run folder (``config.json``, and ``model.zip`` unless ``model`` is given).
        name: The shipped name: lower case letters, digits and ``-``.
        evaluation: `agents.evaluation.summarize` of the policy on `CARD_EPISODES`, or for a
            policy of clutter rounds (a summary with ``gsr``) `agents.clutter.summarize_rounds`
            on `CARD_ROUNDS`.
        notes: A line for the card (how the run was chosen, what ran alongside).
        out_dir: Where the folder goes. Defaults to the package's `POLICIES_DIR`.
        model: One of the run's checkpoints to ship instead of its final ``model.zip`` (a
            run stopped after it, or a budget chosen in advance); it is copied as
            ``model.zip`` and the card's budget is its step count. Defaults to the final model.

    Returns:
        The new folder.

    Raises:
        ValueError: If the name is malformed, the run is unfinished or the files exceed
            `MAX_BYTES`.
    """
    if not re.fullmatch(r"[a-z][a-z0-9-]*", name):
        raise ValueError(f"a shipped name is lower case [a-z0-9-], got {name!r}")
    run = pathlib.Path(run)
    source = run / "model.zip" if model is None else pathlib.Path(model)
    files = {"model.zip": source, "config.json": run / "config.json"}
    missing = [str(f) for f in files.values() if not f.is_file()]
    if missing:
        raise ValueError(f"{run} is not a finished run: it lacks {missing}")
    record = json.loads((run / "config.json").read_text())
    steps = _timesteps(source)
    finished = model is None
    folder = pathlib.Path(out_dir) / name
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(files["config.json"], folder / "config.json")
    _copy_without_optimizers(source, folder / "model.zip")
    if "gsr" in evaluation:
        keys: tuple[str, ...] = ("rounds", "attempts", "placed", "cleared", "gsr", "gsr_ci95")
        keys += ("dr", "dr_ci95", "outcomes", "ended")
        measured = {"rounds_set": CARD_ROUNDS, **{k: evaluation[k] for k in keys}}
    else:
        keys = ("episodes", "success", "ci95", "outcomes", "by_category")
        measured = {"episodes_set": CARD_EPISODES, **{k: evaluation[k] for k in keys}}
    card = {
        "format": CARD_FORMAT,
        "name": name,
        "config": record.get("config"),
        "algorithm": record.get("algorithm"),
        "budget": {
            "episodes": steps,
            "model": "the run's final model" if finished else f"checkpoint {source.name}",
            # The Monitor clock: all of a resumed run (its record times the last call only).
            "train_wall_s": _seconds_at(run, steps),
        },
        "versions": record.get("versions"),
        "evaluation": measured,
        "notes": notes,
    }
    write_json_atomic(folder / "card.json", card)
    size = sum(f.stat().st_size for f in folder.iterdir())
    if size > MAX_BYTES:
        shutil.rmtree(folder)
        raise ValueError(f"{run}'s shipped files would take {size} bytes, over {MAX_BYTES}")
    return folder


def _copy_without_optimizers(source: pathlib.Path, target: pathlib.Path) -> None:
    """Copy an SB3 model zip leaving out its optimizers' states (``*optimizer*.pth``).

    A shipped policy acts; it is not trained on, so Adam's moments (twice the weights) would
    only take space. `agents.rl.models.load_weights` accepts a zip without them.
    """
    with zipfile.ZipFile(source) as inp, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as out:
        for info in inp.infolist():
            if not (info.filename.endswith(".pth") and "optimizer" in info.filename):
                out.writestr(info, inp.read(info.filename))
