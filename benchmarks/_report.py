"""What every benchmark shares: the report (written as JSON if asked, printed) and ``--cem``."""

from __future__ import annotations

import json
import pathlib


def emit(report: dict, out: str | pathlib.Path | None) -> None:
    """Write ``report`` as JSON to ``out`` (creating its folder) when given, then print it."""
    if out:
        path = pathlib.Path(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report, indent=1))
    print(json.dumps(report, indent=1))


def cem_changes(text: str | None) -> dict:
    """A ``--cem`` option's JSON object of `agents.cem.CEMConfig` fields to change ({} for none).

    Raises:
        SystemExit: with a clear message for text that is not a JSON object.
    """
    if not text:
        return {}
    try:
        changes = json.loads(text)
    except json.JSONDecodeError as error:
        raise SystemExit(f"--cem must be a JSON object, got {text!r}: {error}") from None
    if not isinstance(changes, dict):
        raise SystemExit(f"--cem must be a JSON object of CEMConfig fields, got {text!r}")
    return changes


CEM_HELP = (
    "JSON object of agents.cem.CEMConfig fields to change in the CEM planner, e.g. "
    "'{\"robust_spacing\": [0.01, 0.25]}' (default: the planner as shipped)"
)
