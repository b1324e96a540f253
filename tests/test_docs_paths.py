"""Nothing under docs/ records a machine's absolute path (issue 8): commands are relative."""

import pathlib
import re

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs"
# An absolute path into a home, work or temporary folder; not preceded by a host name or word
# character, so URLs such as https://example.org/home/ do not count.
ABSOLUTE = re.compile(rb"(?<![\w.\-/~])/(?:work|home|tmp|root|Users|mnt|private|var/folders)/")
WINDOWS = re.compile(rb"\b[A-Za-z]:\\\\?(?:Users|home|work)\b")


def test_docs_hold_no_absolute_paths():
    files = [p for p in DOCS.rglob("*") if p.is_file()]
    assert files, "docs/ is empty"
    found = {}
    for path in files:
        data = path.read_bytes()
        hits = [m.group().decode("latin-1") for m in ABSOLUTE.finditer(data)]
        hits += [m.group().decode("latin-1") for m in WINDOWS.finditer(data)]
        if hits:
            found[str(path.relative_to(DOCS))] = sorted(set(hits))
    assert not found, f"absolute paths in docs/: {found} (record commands relative to the repo)"


def test_the_pattern_catches_what_the_issue_found():
    old = b'"command": "vrgrasp dataset generate --out /work/data/full"'
    assert ABSOLUTE.search(old)
    assert not ABSOLUTE.search(b'"command": "vrgrasp dataset generate --out data/full"')
    assert not ABSOLUTE.search(b"see https://example.org/home/page")
