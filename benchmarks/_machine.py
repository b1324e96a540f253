"""Where a benchmark runs: one pinned core, what the machine is, its command line, quiet stdout.

Used by `benchmarks/env_throughput.py`; nothing here measures anything. `machine_info` is what
a report records beside its figures so they can be compared across machines.
"""

from __future__ import annotations

import contextlib
import os
import platform
import sys

import numpy as np


# -- the machine -------------------------------------------------------------------
def pin_to_one_core(cpu: int | None) -> int | None:
    """Pin this process to one CPU (the first allowed one unless `cpu` is given)."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    chosen = allowed[0] if cpu is None else int(cpu)
    os.sched_setaffinity(0, {chosen})
    return chosen


def package_version(name: str) -> str:
    """The installed version of distribution `name`, or "unknown"."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return "unknown"


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (else `platform.processor()` or "unknown")."""
    model = platform.processor() or "unknown"
    with contextlib.suppress(OSError), open("/proc/cpuinfo") as handle:
        for line in handle:
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return model


def machine_info(cpu: int | None) -> dict:
    """What the figures were measured on: platform, CPU, pinning and package versions."""
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "pinned_cpu": cpu,
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "pybullet": package_version("pybullet"),
        "numpy": np.__version__,
        "gymnasium": package_version("gymnasium"),
        "vrgrasp": package_version("vrgrasp"),
    }


def recorded_command(argv: list[str]) -> str:
    """This run's command line with paths inside the repository made relative to its root."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    parts = ["python"]
    for arg in argv:
        if os.path.isabs(arg) and os.path.commonpath([root, os.path.abspath(arg)]) == root:
            arg = os.path.relpath(arg, root)
        parts.append(arg)
    return " ".join(parts)


def progress_bar(total: int, desc: str, enabled: bool):
    """A tqdm bar on stderr (or None when disabled)."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        enabled = False
    if not enabled:
        return None
    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False, disable=None)


@contextlib.contextmanager
def stdout_to_stderr():
    """Send file descriptor 1 to stderr inside the block, so stdout holds only the report.

    pybullet's C code prints to the stdout file descriptor ("argv[0]=" on every connection).
    """
    sys.stdout.flush()
    saved_stdout = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved_stdout, 1)
        os.close(saved_stdout)
