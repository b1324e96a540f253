"""The `vrgrasp` command line: one entry point over grasp_env, critic and agents.

It sits above the three packages (vrgrasp -> agents -> critic -> grasp_env) and imports each
lazily, so `vrgrasp assets ...` works without torch.
"""

__all__ = ["main"]


def main(argv=None) -> int:
    """Run the command line (see `vrgrasp --help`)."""
    from vrgrasp.cli import main as _main

    return _main(argv)
