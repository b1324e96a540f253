"""`vrgrasp critic ...`: train the shape and outcome networks, evaluate, export weights.

Imports torch only when a critic command runs.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys

__all__ = ["TABLE_CRITICS", "add_critic"]

TABLE_CRITICS: tuple[str, ...] = ("baseline", "geometry-aware")
"""The critics ``critic evaluate`` and ``critic check`` compare when none are named.

Not `critic.RECOMMENDED`: the report is the paper's Tables I/II, the baseline against the
geometry-aware critic, and the recorded tables (``docs/critic_results.md``, ``make
critic-eval``) and the two cards' check figures were made with this pair. Name other critics
with ``--critics`` (``--critics generalist``)."""


def _common(p: argparse.ArgumentParser, out_default: str) -> None:
    p.add_argument(
        "--data",
        nargs="+",
        default=["data/full"],
        help="dataset folder(s), trained on as their union (default: data/full)",
    )
    p.add_argument("--out", default=out_default, help=f"run folder (default: {out_default})")
    p.add_argument("--steps", type=int, default=None, help="optimizer steps")
    p.add_argument("--batch-scenes", type=int, default=None, help="scenes per step")
    p.add_argument("--lr", type=float, default=None, help="Adam learning rate")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--checkpoint-every", type=int, default=None)
    p.add_argument(
        "--allow-incomplete", action="store_true", help="use an unfinished dataset's units"
    )
    p.add_argument(
        "--aim",
        choices=["view", "content"],
        default=None,
        help="where views of other cameras are resampled to (default: view)",
    )
    p.add_argument(
        "--depth-noise",
        choices=["none", "default", "giga"],  # grasp_env.depth_noise.NAMED_MODELS
        default="none",
        help="train on input depth corrupted by a sensor model (grasp_env.depth_noise): "
        "default (RealSense-like, DepthNoise()) or giga (DepthNoise.giga()); default: none",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _overrides(args: argparse.Namespace, names: tuple[str, ...]) -> dict:
    data = args.data if isinstance(args.data, str) else tuple(args.data)
    out = {"data": data, "out": args.out, "allow_incomplete": args.allow_incomplete}
    from grasp_env.depth_noise import named_depth_noise

    noise = named_depth_noise(args.depth_noise)
    if noise is not None:
        out["depth_noise"] = noise
    for name in names:
        value = getattr(args, name, None)
        if value is not None:
            out[name] = value
    return out


_TRAIN_KEYS = ("steps", "batch_scenes", "lr", "seed", "checkpoint_every", "aim")


def _train_shape(args: argparse.Namespace) -> int:
    from critic.train import ShapeTrainConfig, train_shape

    config = ShapeTrainConfig(**_overrides(args, _TRAIN_KEYS))
    result = train_shape(config, progress=not args.quiet)
    print(json.dumps(result, indent=1))
    return 0


def _train_outcome(args: argparse.Namespace) -> int:
    from critic.models import OutcomeConfig
    from critic.train import OutcomeTrainConfig, train_outcome

    keys = ("grasps_per_scene", "init", "extra_fraction", "val_every", "depth_noise_share")
    kw = _overrides(args, (*_TRAIN_KEYS, *keys))
    crop = {} if args.crop_side_margin is None else {"crop_side_margin_m": args.crop_side_margin}
    kw.update(
        shape_checkpoint=args.shape,
        fine_tune=args.fine_tune,
        model=OutcomeConfig(kind=args.model, **crop),
        extra_data=tuple(args.extra_data),
    )
    result = train_outcome(OutcomeTrainConfig(**kw), progress=not args.quiet)
    print(json.dumps(result, indent=1))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    import critic
    from critic.api import SHIPPED, record_metrics
    from critic.data import pack_scenes
    from critic.evaluate import write_report
    from critic.train import TRAIN_ELEVATIONS

    diverse = None
    if args.diverse_data is not None:  # checked first: it refuses any training-split object
        from critic.evaluate_diverse import load_diverse_test

        diverse = load_diverse_test(args.diverse_data, progress=not args.quiet)
    loaded = {spec: critic.load(spec) for spec in args.critics}
    critics = {c.kind: c for c in loaded.values()}
    test = pack_scenes(args.data, "test", progress=not args.quiet)
    train = None
    if args.train_scenes > 0:
        train = pack_scenes(args.data, "train", TRAIN_ELEVATIONS, progress=not args.quiet)
    command = "vrgrasp critic evaluate " + " ".join(shlex.quote(a) for a in sys.argv[3:])
    report = write_report(
        critics,
        test,
        train,
        out=args.out,
        shape_scenes=args.shape_scenes,
        train_scenes=args.train_scenes,
        progress=not args.quiet,
        command=command.strip(),
        diverse=diverse,
    )
    for spec, c in loaded.items():
        if args.record and spec in SHIPPED:
            kind = c.kind
            res = report["critics"][kind]
            metrics = {
                "novel_objects_accuracy_by_elevation": {
                    e: round(v["all"], 2) for e, v in res["accuracy"]["by_elevation"].items()
                },
                "novel_objects_accuracy_by_group": {
                    g: round(v["all"], 2) for g, v in res["accuracy"]["by_group"].items()
                },
                "train_objects_accuracy": res.get("train_accuracy"),
                "ece": res["calibration"]["ece"],
                "test_digest": report["test_digest"],
                "command": report["command"],
            }
            if kind == "geometry-aware" and report.get("shape_iou"):
                metrics["shape_iou"] = report["shape_iou"]["mean"]
            if diverse is not None:
                metrics.update(_diverse_metrics(report["diverse_test"], kind))
            record_metrics(c.meta["path"], metrics)
    for kind, res in report["critics"].items():
        groups = res["accuracy"]["by_group"]
        print(
            f"{kind}: novel objects, seen elevations {groups['seen']['all']:.1f} %, novel "
            f"elevations {groups['novel']['all']:.1f} %"
        )
    if diverse is not None:
        section = report["diverse_test"]
        for kind, res in section["critics"].items():
            print(
                f"{kind}: {section['objects']} diverse-test objects {res['accuracy']:.1f} % "
                f"(balanced {res['balanced_accuracy']:.1f} %)"
            )
    print(f"wrote {args.out}/critic_results.md")
    return 0


def _diverse_metrics(section: dict, kind: str) -> dict:
    """The card's diverse-test figures: accuracy overall, per elevation and category, digest."""
    res = section["critics"][kind]
    return {
        "diverse_test_accuracy": {
            "all": round(res["accuracy"], 2),
            "balanced": round(res["balanced_accuracy"], 2),
            "by_elevation": {e: round(v["accuracy"], 2) for e, v in res["by_elevation"].items()},
            "by_category": {c: round(v["accuracy"], 2) for c, v in res["by_category"].items()},
            "objects": section["objects"],
        },
        "diverse_test_digest": section["digest"],
    }


def _export(args: argparse.Namespace) -> int:
    from critic.api import export_weights

    recipe = json.loads(args.recipe) if args.recipe else {}
    path = export_weights(args.checkpoint, args.out, recipe=recipe)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB) and {path.with_suffix('.json')}")
    return 0


def _check(args: argparse.Namespace) -> int:
    import critic
    from critic.api import record_metrics
    from critic.evaluate import check_accuracy, make_check_set

    digest = make_check_set(args.data, workers=args.workers, progress=not args.quiet)
    for spec in args.critics:
        c = critic.load(spec)
        accuracy = check_accuracy(c, args.data)
        print(f"{c.kind}: {accuracy:.2f} % on the check set ({args.data}, digest {digest[:12]})")
        if args.record:
            record_metrics(
                c.meta["path"], {"check": {"accuracy": round(accuracy, 3), "digest": digest}}
            )
    return 0


def add_critic(sub) -> None:
    """Add the ``critic`` subcommands to the `vrgrasp` parser."""
    critic = sub.add_parser("critic", help="the geometry-aware grasp critic").add_subparsers(
        dest="critic_command", required=True
    )
    shape = critic.add_parser("train-shape", help="stage 1: the shape network from 2D views")
    _common(shape, "runs/shape")
    shape.set_defaults(func=_train_shape)

    outcome = critic.add_parser("train-outcome", help="stage 2: an outcome network")
    _common(outcome, "runs/outcome")
    outcome.add_argument("--model", choices=["baseline", "geometry-aware"], required=True)
    outcome.add_argument("--shape", default=None, help="stage-1 checkpoint (geometry-aware)")
    outcome.add_argument("--fine-tune", action="store_true", help="train the shape network too")
    outcome.add_argument("--grasps-per-scene", type=int, default=None)
    outcome.add_argument(
        "--init", default=None, help="start from this critic (shipped name, checkpoint, weights)"
    )
    outcome.add_argument(
        "--extra-data",
        nargs="*",
        default=[],
        help="scene folders trained on beside --data (e.g. vrgrasp agents mine's output)",
    )
    outcome.add_argument(
        "--extra-fraction", type=float, default=None, help="share of each batch from them"
    )
    outcome.add_argument("--val-every", type=int, default=None, help="steps between validations")
    outcome.add_argument(
        "--depth-noise-share",
        type=float,
        default=None,
        help="with --depth-noise, the share of input views it corrupts, in (0, 1] (default 1)",
    )
    outcome.add_argument(
        "--crop-side-margin",
        type=float,
        default=None,
        help="metres the local shape crop reaches past each side of the fingers (geometry-aware; "
        "default: critic.inputs.CROP_SIDE_MARGIN_M, 0.001, every shipped critic's)",
    )
    outcome.set_defaults(func=_train_outcome)

    evaluate = critic.add_parser("evaluate", help="Tables I/II, shape IoU, plots into docs/")
    evaluate.add_argument("--data", default="data/full")
    evaluate.add_argument(
        "--critics",
        nargs="+",
        default=list(TABLE_CRITICS),
        help="shipped names or checkpoint paths (default: baseline geometry-aware, the paper's "
        "Tables I/II pair)",
    )
    evaluate.add_argument("--out", default="docs", help="docs folder (default: docs)")
    evaluate.add_argument("--shape-scenes", type=int, default=84)
    evaluate.add_argument("--train-scenes", type=int, default=300)
    evaluate.add_argument(
        "--diverse-data",
        default=None,
        help="also report accuracy on this dataset of diverse-test objects only (never trained "
        "on; vrgrasp dataset generate --preset diverse-test), e.g. data/diverse-test",
    )
    evaluate.add_argument(
        "--record", action="store_true", help="store the figures in the shipped weights' cards"
    )
    evaluate.add_argument("--quiet", action="store_true")
    evaluate.set_defaults(func=_evaluate)

    check = critic.add_parser("check", help="accuracy on the small deterministic check set")
    check.add_argument("--data", default="out/critic_check", help="where the set is generated")
    check.add_argument(
        "--critics",
        nargs="+",
        default=list(TABLE_CRITICS),
        help="shipped names or checkpoint paths (default: baseline geometry-aware)",
    )
    check.add_argument("--workers", type=int, default=2)
    check.add_argument("--record", action="store_true", help="store it in the weights' cards")
    check.add_argument("--quiet", action="store_true")
    check.set_defaults(func=_check)

    export = critic.add_parser("export", help="a stage-2 checkpoint as shippable weights")
    export.add_argument("checkpoint")
    export.add_argument("--out", required=True, help="e.g. critic/weights/geometry-aware.pt")
    export.add_argument("--recipe", default=None, help="JSON recording how it was made")
    export.set_defaults(func=_export)
