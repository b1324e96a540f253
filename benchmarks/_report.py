"""What every benchmark does with its report: write the JSON (if asked) and print it."""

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
