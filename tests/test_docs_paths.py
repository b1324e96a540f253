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


# A repository path the docs or the README name in prose or in a command: a script, a record,
# an image, an example; relative to the repository root. Markdown link targets (`](...)`) are
# relative to their page and checked by the strict site build instead; globs are not paths.
NAMED_PATH = re.compile(
    r"(?<![\w./-])(?<!\]\()"
    r"((?:docs|benchmarks|experiments|examples|critic/weights|grasp_env|agents|critic)"
    r"/[\w./-]*\.(?:json|py|png|md|csv|pt|npz))\b"
)


def _named_paths(text: str) -> set[str]:
    return {m.group(1) for m in NAMED_PATH.finditer(text) if "*" not in m.group(1)}


def test_paths_named_in_readme_and_docs_exist():
    root = DOCS.parent
    pages = [root / "README.md", *sorted(DOCS.rglob("*.md"))]
    missing = {}
    for page in pages:
        text = page.read_text(encoding="utf-8")
        gone = sorted(p for p in _named_paths(text) if not (root / p).exists())
        if gone:
            missing[str(page.relative_to(root))] = gone
    assert not missing, f"pages name files that do not exist (moved?): {missing}"


def test_the_path_pattern_finds_commands_and_records():
    text = (
        "`python benchmarks/camera_grid.py --out docs/benchmarks/x.json`, see "
        "experiments/records/cem_ablation.json and https://example.org/docs/a.json; "
        "[a record](benchmarks/rl_throughput.json)"
    )
    assert _named_paths(text) == {
        "benchmarks/camera_grid.py",
        "docs/benchmarks/x.json",
        "experiments/records/cem_ablation.json",
    }
