"""`vrgrasp`: objects, datasets, the critic, mining, RL, the VGN peer and the demo, by command.

Each subcommand imports what it needs when it runs, so the CLI starts fast and the world-only
commands never import torch.
"""

from __future__ import annotations

import argparse
import json
import sys

__all__ = ["main", "build_parser"]


def _asset_names(args: argparse.Namespace) -> list[str]:
    """The objects `assets build` / `assets list` select: names, or splits x categories."""
    from grasp_env.objects import DIVERSE_FAMILIES, list_objects

    if args.names:
        return list(args.names)
    categories: list[str | None] = []
    for category in args.category or [None]:
        categories += list(DIVERSE_FAMILIES) if category == "families" else [category]
    names: list[str] = []
    for split in args.split or [None]:
        for category in categories:
            names += [n for n in list_objects(split=split, category=category) if n not in names]
    return names


def _assets_build(args: argparse.Namespace) -> int:
    from grasp_env.objects import build_all, build_object, cache_dir

    names = _asset_names(args)
    if args.force:
        from tqdm import tqdm

        assets = [build_object(name, force=True) for name in tqdm(names, desc="rebuilding")]
    else:
        assets = build_all(names, workers=args.workers, progress=True)
    print(f"{len(assets)} objects ready in {cache_dir() / 'objects'}")
    return 0


def _assets_list(args: argparse.Namespace) -> int:
    from grasp_env.objects.split import split_of

    names = _asset_names(args)
    if args.json:
        print(json.dumps(names))
    else:
        for name in names:
            print(f"{name}\t{split_of(name)}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from vrgrasp.demo import run_demo

    run_demo(out_dir=args.out, seed=args.seed, objects=args.objects, critic_name=args.critic)
    return 0


def _dataset_generate(args: argparse.Namespace) -> int:
    from grasp_env.dataset.runner import generate_dataset

    result = generate_dataset(
        args.preset,
        args.out,
        workers=args.workers,
        backend=args.backend,
        address=args.address,
        seed=args.seed,
        progress=not args.quiet,
        objects=args.objects,
    )
    totals = result["totals"]
    state = "complete" if result["complete"] else "INCOMPLETE"
    print(
        f"{args.out}: {state}, {len(result['units'])}/{result['n_units']} units, "
        f"{totals['n_grasps']} grasps, {totals['n_scenes']} scenes, {totals['n_views']} views "
        f"({result['generated']} units generated now); digest {result['digest']}"
    )
    if args.objects:  # a subset asked for: done when its units are
        from grasp_env.dataset.presets import DatasetPreset
        from grasp_env.dataset.units import plan_units

        wanted = set(args.objects)
        units = plan_units(DatasetPreset.from_dict(result["preset"]))
        asked = sum(u.object in wanted for u in units)
        finished = sum(e["object"] in wanted for e in result["units"].values())
        print(f"{finished} of the {asked} units of the {len(wanted)} objects asked for are done")
        return 0 if finished == asked else 1
    return 0 if result["complete"] else 1


_RESHOOT_RANGES: tuple[tuple[str, str, str], ...] = (
    ("--distance", "distance", "eye-to-aim distance range, metres"),
    ("--fov", "fov_deg", "vertical field of view range, degrees"),
    ("--target-height", "target_height", "aim height above the placement point, metres"),
)
"""``dataset reshoot``'s range flags and the `grasp_env.camera.CameraRanges` fields they set."""


def _dataset_reshoot(args: argparse.Namespace) -> int:
    from grasp_env.camera import CameraRanges
    from grasp_env.dataset.runner import reshoot_dataset

    given = {field: getattr(args, field) for _, field, _ in _RESHOOT_RANGES}
    given["aim_offset"] = args.aim_offset
    ranges = CameraRanges(  # what is not given keeps CameraRanges' default
        **{k: tuple(v) if isinstance(v, list) else v for k, v in given.items() if v is not None}
    )
    result = reshoot_dataset(
        args.source,
        args.out,
        ranges,
        views_seed=args.views_seed,
        workers=args.workers,
        progress=not args.quiet,
        allow_incomplete=args.allow_incomplete,
    )
    totals = result["totals"]
    print(
        f"{args.out}: {totals['n_views']} views of {totals['n_scenes']} scenes rendered anew "
        f"({result['generated']} units now), {totals['n_grasps']} grasps kept; "
        f"digest {result['digest']}"
    )
    return 0


def _dataset_verify(args: argparse.Namespace) -> int:
    from grasp_env.dataset.verify import verify_dataset

    report = verify_dataset(args.dir)
    print(json.dumps(report, indent=1, sort_keys=True))
    for error in report["errors"]:
        print(f"vrgrasp dataset verify: {error}", file=sys.stderr)
    return 0 if report["ok"] else 1


def _dataset_stats(args: argparse.Namespace) -> int:
    from grasp_env.dataset.stats import dataset_stats, format_table

    stats = dataset_stats(args.dir, png=args.out, seed=args.seed)
    print(format_table(stats))
    if args.json:
        print(json.dumps(stats, indent=1, sort_keys=True))
    print(f"wrote {stats['png']}")
    return 0


def _add_dataset(sub) -> None:
    dataset = sub.add_parser("dataset", help="the VRGrasp-101 grasp dataset").add_subparsers(
        dest="dataset_command", required=True
    )
    gen = dataset.add_parser("generate", help="generate (or resume) a dataset")
    gen.add_argument(
        "--preset",
        default="small",
        help="a shipped preset: small, full (the 101 tableware objects), diverse-test "
        "(evaluation sets of the diverse test objects), diverse, diverse-small (the diverse "
        "training objects), clutter, clutter-small (packed and pile clutter scenes of the "
        "training objects); or a preset JSON path",
    )
    gen.add_argument("--out", required=True, help="output folder (resumed if it exists)")
    gen.add_argument("--workers", type=int, default=1, help="parallel processes / Ray CPUs")
    gen.add_argument("--backend", choices=["local", "ray"], default="local")
    gen.add_argument("--address", default=None, help="Ray cluster address (ray backend)")
    gen.add_argument("--seed", type=int, default=None, help="master seed (default: preset's)")
    gen.add_argument(
        "--objects",
        nargs="+",
        default=None,
        metavar="NAME",
        help="generate only these objects' units (a subset first; rerun without it to finish)",
    )
    gen.add_argument("--quiet", action="store_true", help="no progress bar")
    gen.set_defaults(func=_dataset_generate)
    reshoot = dataset.add_parser(
        "reshoot",
        help="render a finished dataset's scenes anew under random cameras (labels kept, "
        "no physics: minutes, not hours)",
    )
    reshoot.add_argument("source", help="a complete dataset folder (see --allow-incomplete)")
    reshoot.add_argument("--out", required=True, help="output folder (resumed if it exists)")
    for flag, field, what in _RESHOOT_RANGES:
        reshoot.add_argument(
            flag,
            type=float,
            nargs=2,
            dest=field,
            metavar=("LOW", "HIGH"),
            help=f"{what} (default: grasp_env.camera.CameraRanges().{field})",
        )
    reshoot.add_argument(
        "--aim-offset",
        type=float,
        help="the aim also moves up to this far off the placement point in x and y, metres "
        "(default: CameraRanges().aim_offset, none)",
    )
    reshoot.add_argument("--views-seed", type=int, default=0, help="seed of the new views")
    reshoot.add_argument("--workers", type=int, default=1, help="parallel processes")
    reshoot.add_argument(
        "--allow-incomplete",
        action="store_true",
        help="reshoot the finished units of a dataset still being generated (rerun to add more)",
    )
    reshoot.add_argument("--quiet", action="store_true", help="no progress bar")
    reshoot.set_defaults(func=_dataset_reshoot)
    verify = dataset.add_parser("verify", help="check every shard against the manifest")
    verify.add_argument("dir")
    verify.set_defaults(func=_dataset_verify)
    stats = dataset.add_parser("stats", help="success rates, outcomes, perturbations, a PNG")
    stats.add_argument("dir")
    stats.add_argument("--out", default=None, help="PNG path (default: DIR/stats.png)")
    stats.add_argument("--seed", type=int, default=0, help="which sample views to show")
    stats.add_argument("--json", action="store_true", help="also print the stats as JSON")
    stats.set_defaults(func=_dataset_stats)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the `vrgrasp` command."""
    from critic.shipped import RECOMMENDED  # a name only: no torch

    parser = argparse.ArgumentParser(prog="vrgrasp", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    assets = sub.add_parser(
        "assets", help="the objects: 101 tableware, the diverse families, Kuka's random_urdfs"
    ).add_subparsers(dest="assets_command", required=True)
    selection = argparse.ArgumentParser(add_help=False)
    selection.add_argument(
        "--split",
        action="append",
        help="objects of this split: train, test (the 101), diverse-train, diverse-test, "
        "eval-only (repeatable); without --split or names: the 101 tableware objects, or "
        "every object of the --category",
    )
    selection.add_argument(
        "--category",
        action="append",
        help="objects of this category (repeatable; 'families' = every procedural family)",
    )
    build = assets.add_parser(
        "build",
        parents=[selection],
        help="build and cache objects (the 101 by default; "
        "e.g. --split diverse-train --split diverse-test --category families)",
    )
    build.add_argument("names", nargs="*", help="object names (default: the selection)")
    build.add_argument("--workers", type=int, default=1, help="parallel processes")
    build.add_argument("--force", action="store_true", help="rebuild even if cached")
    build.set_defaults(func=_assets_build)
    listing = assets.add_parser(
        "list", parents=[selection], help="list object names and their split"
    )
    listing.set_defaults(names=[])
    listing.add_argument("--json", action="store_true")
    listing.set_defaults(func=_assets_list)

    demo_line = f"CEM with the recommended critic ({RECOMMENDED}) grasps the 21 novel objects"
    demo = sub.add_parser("demo", help=demo_line, description=demo_line)
    demo.add_argument("--out", default="out/demo", help="output directory for demo.png/json")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--objects", nargs="*", default=None, help="object names (default: novel)")
    demo.add_argument(
        "--critic",
        default=RECOMMENDED,
        help=f"shipped critic name or path (default: critic.RECOMMENDED, {RECOMMENDED})",
    )
    demo.set_defaults(func=_demo)
    _add_dataset(sub)
    from vrgrasp.agents_cli import add_agents
    from vrgrasp.critic_cli import add_critic
    from vrgrasp.rl_cli import add_rl
    from vrgrasp.vgn_cli import add_vgn

    add_critic(sub)
    add_agents(sub)
    add_rl(sub)
    add_vgn(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse arguments and run the chosen subcommand; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, KeyError, FileNotFoundError) as err:
        print(f"vrgrasp: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
