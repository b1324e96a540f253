from vrgrasp.cli import main


def test_stats_writes_png_and_prints_table(reference_dataset, tmp_path, capsys):
    png = tmp_path / "stats.png"
    assert main(["dataset", "stats", str(reference_dataset), "--out", str(png)]) == 0
    out = capsys.readouterr().out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    lines = out.splitlines()
    assert lines[0].split()[:3] == ["category", "grasps", "success"]
    assert any(line.startswith("bottle") for line in lines)
    assert any(line.startswith("all") for line in lines)
    assert "perturbation scale" in out
