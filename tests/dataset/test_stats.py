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
    kinds = [line.split()[0] for line in lines if line.split()[0] in ("demonstration", "searched")]
    assert kinds == ["demonstration"]  # a single-object dataset stores no demonstrator tries


def test_stats_count_every_grasp_once_by_kind(clutter_small, reference_dataset, tmp_path):
    from grasp_env.dataset.stats import dataset_stats

    for root, tries in ((reference_dataset, False), (clutter_small, True)):
        stats = dataset_stats(root, png=tmp_path / "stats.png")
        kinds = stats["per_kind"]
        assert sum(row["n"] for row in kinds.values()) == stats["grasps"]
        assert kinds["demonstration"]["success_rate"] == 1.0  # a demonstration held its object
        assert kinds["perturbed"]["n"] == sum(r["n"] for r in stats["per_scale"].values())
        assert (kinds["searched"]["n"] > 0) == tries  # only a clutter unit stores its tries
        for row in kinds.values():
            assert sum(row["outcomes"].values()) == row["n"]


def test_stats_of_a_clutter_dataset_count_the_multiple_picks(clutter_small, tmp_path, capsys):
    from grasp_env.dataset.stats import dataset_stats
    from grasp_env.dataset.storage import read_manifest
    from grasp_env.envs.clutter_rounds import CLUTTER_OUTCOMES

    png = tmp_path / "stats.png"
    assert main(["dataset", "stats", str(clutter_small), "--out", str(png)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[3:] == list(CLUTTER_OUTCOMES)
    assert any(line.startswith("clutter") for line in lines)
    stats = dataset_stats(clutter_small, png=png)
    totals = read_manifest(clutter_small)["totals"]
    assert sum(stats["outcomes"].values()) == stats["grasps"] == totals["n_grasps"]
    assert stats["demos"]["n"] > 0 and stats["demos"]["mean_tries"] >= 1
