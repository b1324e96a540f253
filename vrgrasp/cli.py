"""`vrgrasp`: build the objects, run the demo, (later) generate data and train the critic.

Each subcommand imports what it needs when it runs, so the CLI starts fast and the world-only
commands never import torch.
"""

from __future__ import annotations

import argparse
import json
import sys

__all__ = ["main", "build_parser"]


def _assets_build(args: argparse.Namespace) -> int:
    from grasp_env.objects import build_all, build_object, cache_dir, list_objects

    names = args.names or list_objects()
    if args.force:
        from tqdm import tqdm

        assets = [build_object(name, force=True) for name in tqdm(names, desc="rebuilding")]
    else:
        assets = build_all(names, workers=args.workers, progress=True)
    print(f"{len(assets)} objects ready in {cache_dir() / 'objects'}")
    return 0


def _assets_list(args: argparse.Namespace) -> int:
    from grasp_env.objects import list_objects
    from grasp_env.objects.split import split_of

    names = list_objects(split=args.split, category=args.category)
    if args.json:
        print(json.dumps(names))
    else:
        for name in names:
            print(f"{name}\t{split_of(name)}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from vrgrasp.demo import run_demo

    run_demo(out_dir=args.out, seed=args.seed, objects=args.objects)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the `vrgrasp` command."""
    parser = argparse.ArgumentParser(prog="vrgrasp", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    assets = sub.add_parser("assets", help="the 101 procedural objects").add_subparsers(
        dest="assets_command", required=True
    )
    build = assets.add_parser("build", help="build and cache objects (all by default)")
    build.add_argument("names", nargs="*", help="object names (default: all 101)")
    build.add_argument("--workers", type=int, default=1, help="parallel processes")
    build.add_argument("--force", action="store_true", help="rebuild even if cached")
    build.set_defaults(func=_assets_build)
    listing = assets.add_parser("list", help="list object names and their split")
    listing.add_argument("--split", choices=["train", "test"], default=None)
    listing.add_argument("--category", default=None)
    listing.add_argument("--json", action="store_true")
    listing.set_defaults(func=_assets_list)

    demo = sub.add_parser("demo", help="grasp the 21 novel objects with mesh-computed grasps")
    demo.add_argument("--out", default="out/demo", help="output directory for demo.png/json")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--objects", nargs="*", default=None, help="object names (default: novel)")
    demo.set_defaults(func=_demo)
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
