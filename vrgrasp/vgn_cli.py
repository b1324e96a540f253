"""`vrgrasp vgn ...`: train the VGN peer on a clutter dataset, and export a planner file.

Imports torch only when a vgn command runs.
"""

from __future__ import annotations

import argparse
import json

__all__ = ["add_vgn"]


def _train(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from agents.vgn.train import VGNTrainConfig, train_vgn

    fields = {
        "steps": args.steps,
        "batch_size": args.batch_size,
        "lr": args.lr,
        "seed": args.seed,
        "validate_every": args.validate_every,
        "checkpoint_every": args.checkpoint_every,
        "validation_every": args.validation_every,
    }
    config = replace(VGNTrainConfig(), **{k: v for k, v in fields.items() if v is not None})
    if args.clean:
        config = replace(config, depth_noise=False)
    summary = train_vgn(
        args.data, args.out, config, progress=not args.quiet, max_steps=args.max_steps
    )
    print(json.dumps({k: summary[k] for k in ("step", "complete", "validation", "seconds")}))
    state = "done" if summary["complete"] else "paused (run it again to go on)"
    accuracy = summary["validation"].get("accuracy")
    shown = "n/a" if accuracy is None else f"{accuracy:.1%}"
    print(f"vgn: step {summary['step']} of {config.steps}, {state}; validation accuracy {shown}")
    return 0


def _export(args: argparse.Namespace) -> int:
    import hashlib
    import pathlib

    from agents.vgn.planner import save_vgn
    from agents.vgn.readout import ReadoutConfig
    from agents.vgn.train import planner_from_run
    from grasp_env.dataset.storage import read_manifest

    planner = planner_from_run(args.run, ReadoutConfig(threshold=args.threshold))
    if args.data:
        manifest = read_manifest(args.data)
        planner.card["data"] = {"preset": manifest["preset"]["name"], "digest": manifest["digest"]}
    if args.threshold_record:
        record = json.loads(pathlib.Path(args.threshold_record).read_text())
        planner.card["threshold"] = {
            "value": args.threshold,
            "chosen_on": args.threshold_record,
            "rule": record.get("rule"),
            "command": record.get("command"),
            "rounds": record.get("rounds"),
        }
    save_vgn(planner, args.out)
    out = pathlib.Path(args.out)
    card = {
        **planner.card,
        "readout": {"threshold": args.threshold},
        "sha256": hashlib.sha256(out.read_bytes()).hexdigest(),
        "bytes": out.stat().st_size,
    }
    out.with_suffix(".json").write_text(json.dumps(card, indent=1, sort_keys=True) + "\n")
    print(
        f"vgn: {args.run} at step {planner.card['step']} -> {out} (card {out.with_suffix('.json')})"
    )
    return 0


def add_vgn(sub: argparse._SubParsersAction) -> None:
    """Add ``vgn train`` and ``vgn export`` to the top-level subcommands."""
    vgn = sub.add_parser("vgn", help="the VGN peer: train it, export its planner").add_subparsers(
        dest="vgn_command", required=True
    )
    train = vgn.add_parser("train", help="train (or resume) VGN's network on a clutter dataset")
    train.add_argument("--data", required=True, help="a clutter dataset folder")
    train.add_argument("--out", default="runs/vgn", help="the run's folder (resumed if it exists)")
    train.add_argument("--steps", type=int, default=None, help="optimizer steps (default 4000)")
    train.add_argument("--batch-size", type=int, default=None, help="views per step (default 16)")
    train.add_argument("--lr", type=float, default=None, help="Adam's learning rate")
    train.add_argument("--seed", type=int, default=None)
    train.add_argument("--validate-every", type=int, default=None)
    train.add_argument("--checkpoint-every", type=int, default=None)
    train.add_argument(
        "--validation-every", type=int, default=None, help="one unit in this many validates (10)"
    )
    train.add_argument("--clean", action="store_true", help="train on clean depth (no noise)")
    train.add_argument(
        "--max-steps", type=int, default=None, help="stop after this many steps of this call"
    )
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(func=_train)
    export = vgn.add_parser("export", help="write a run's planner file (agents.vgn.load_vgn)")
    export.add_argument("--run", required=True, help="a vgn train run folder")
    export.add_argument("--out", required=True, help="the planner file (.pt)")
    export.add_argument(
        "--threshold", type=float, default=0.9, help="the readout's quality threshold"
    )
    export.add_argument(
        "--data", help="the clutter dataset it trained on (its digest goes on the card)"
    )
    export.add_argument(
        "--threshold-record",
        help="the study that chose the threshold (experiments/clutter_stop.py)",
    )
    export.set_defaults(func=_export)
