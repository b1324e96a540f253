"""The docs site builds with `mkdocs build --strict`, and the README agrees with the docs.

Strict mode turns every warning into a failure: a broken link or anchor between pages, a page
left out of the nav, a mkdocstrings reference to a name that does not exist, a docstring griffe
cannot parse. The build takes about 10 s.
"""

import html
import importlib.util
import os
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

# The public names the API reference must document (an id per rendered object).
API_ANCHORS = {
    "api/grasp_env/index.html": [
        "grasp_env.list_objects",
        "grasp_env.register_object",
        "grasp_env.observation_from_rgbd",
        "grasp_env.GripperConfig",
        "grasp_env.envs.vr_grasp_v0.VRGraspEnv",
        "grasp_env.camera.CameraRanges",
    ],
    "api/critic/index.html": [
        "critic.api.load",
        "critic.api.GraspCritic",
        "critic.api.GraspCritic.score",
        "critic.shipped.RECOMMENDED",
    ],
    "api/agents/index.html": [
        "agents.CEMPlanner",
        "agents.CEMConfig",
        "agents.Scorer",
        "agents.planners.build",
        "agents.evaluation.episode_set",
    ],
    "api/agents_rl/index.html": ["agents.rl.RLConfig", "agents.rl.train", "agents.rl.load_policy"],
}


def _mkdocs_missing() -> bool:
    return any(
        importlib.util.find_spec(name) is None
        for name in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers")
    )


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> pathlib.Path:
    if _mkdocs_missing():
        pytest.skip('the docs extra is not installed: pip install -e ".[docs]"')
    out = tmp_path_factory.mktemp("site")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,  # the changelog's snippet include is relative to the repository root
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert result.returncode == 0, f"mkdocs build --strict failed:\n{result.stderr[-6000:]}"
    return out


def _text(page: pathlib.Path) -> str:
    return html.unescape(re.sub(r"<[^>]+>", " ", page.read_text(encoding="utf-8")))


def test_site_builds_strict_with_every_page(site):
    assert (site / "index.html").is_file()
    sources = [p for p in DOCS.rglob("*.md")]
    assert len(sources) >= 20
    for source in sources:
        rel = source.relative_to(DOCS).with_suffix("")
        built = site / "index.html" if rel.name == "index" else site / rel / "index.html"
        assert built.is_file(), f"{source.relative_to(ROOT)} was not built"


def test_api_reference_documents_the_public_names(site):
    for page, names in API_ANCHORS.items():
        text = (site / page).read_text(encoding="utf-8")
        missing = [name for name in names if f'id="{name}"' not in text]
        assert not missing, f"{page} documents none of {missing}"
    # a docstring's words, not only a heading: the recommended critic's default is rendered
    assert "RECOMMENDED" in _text(site / "api/critic/index.html")


def test_records_linked_from_pages_are_copied(site):
    assert (site / "benchmarks" / "grasp_success.json").is_file()
    assert (site / "images" / "demo.png").is_file()


def test_changelog_page_includes_the_changelog(site):
    changelog = ROOT / "CHANGELOG.md"
    if not changelog.is_file():
        pytest.skip("no CHANGELOG.md at the repository root yet")
    first = next(line for line in changelog.read_text(encoding="utf-8").splitlines() if line)
    assert first.lstrip("# ").strip() in _text(site / "changelog" / "index.html")


def _table(text: str, header_start: str) -> list[list[str]]:
    """The rows of the Markdown table whose header starts with `header_start`, cells stripped."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip().replace("**", "") for cell in line.strip("|").split("|")])
    return rows


def test_readme_benchmark_table_is_the_benchmarks_own():
    """The README's grasp-success rows are docs/grasp_success.md's, figure for figure."""
    readme = _table((ROOT / "README.md").read_text(encoding="utf-8"), "| method | 21 novel")
    docs = _table((DOCS / "grasp_success.md").read_text(encoding="utf-8"), "| method | 21 novel")
    assert len(readme) == len(docs) >= 10
    assert {r[0]: r[1:6] for r in readme} == {d[0]: d[1:6] for d in docs}


def test_readme_links_point_at_files():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [t for t in targets if "://" not in t]
    assert len(local) >= 10
    missing = sorted({t for t in local if not (ROOT / t).exists()})
    assert not missing, f"README.md links to missing files: {missing}"
