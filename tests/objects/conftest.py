import pytest


@pytest.fixture(autouse=True)
def _tmp_cache(tmp_path, monkeypatch):
    """Every test in this folder uses its own asset cache, never the user's."""
    monkeypatch.setenv("VRGRASP_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"
