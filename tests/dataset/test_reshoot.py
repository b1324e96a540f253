"""A reshoot: a finished dataset's scenes rendered anew under random cameras, labels kept."""

import json

import numpy as np
import pytest

from grasp_env.camera import CameraRanges, intrinsic_cv
from grasp_env.dataset.storage import load_shard, read_manifest
from grasp_env.dataset.verify import verify_dataset

RANGES = CameraRanges(distance=(0.4, 0.9), fov_deg=(35.0, 70.0), aim_offset=0.02)


@pytest.fixture(scope="module")
def reshoot(reference_dataset, tmp_path_factory):
    from grasp_env.dataset.runner import reshoot_dataset

    out = tmp_path_factory.mktemp("reshoot") / "ds"
    result = reshoot_dataset(reference_dataset, out, RANGES, views_seed=3, progress=False)
    return out, result


def _shards(root):
    return {p.name: load_shard(p) for p in sorted((root / "shards").glob("*.h5"))}


def test_a_reshoot_keeps_every_label_and_draws_new_cameras(reference_dataset, reshoot):
    out, result = reshoot
    assert result["complete"] and result["generated"] == result["n_units"]
    source, new = _shards(reference_dataset), _shards(out)
    assert source.keys() == new.keys()
    for name, shard in new.items():
        old = source[name]
        for group in ("grasps", "scenes"):
            for key, array in old[group].items():
                np.testing.assert_array_equal(shard[group][key], array, err_msg=f"{name} {key}")
        for key in ("scene", "elevation_deg", "azimuth_deg"):
            np.testing.assert_array_equal(shard["views"][key], old["views"][key])
        assert shard["views"]["rgb"].shape == old["views"]["rgb"].shape
        if not len(old["views"]["scene"]):  # a unit that found no demonstration
            continue
        assert not np.array_equal(shard["views"]["depth"], old["views"]["depth"])
        assert all(m.sum() > 5 for m in shard["views"]["mask"])  # the object stays in view
        h, w = shard["views"]["depth"].shape[1:]
        fy = np.array([intrinsic_cv(p, w, h)[1, 1] for p in shard["views"]["projection_matrix"]])
        fov = np.degrees(2 * np.arctan(h / 2 / fy))
        assert ((fov > 35.0 - 1e-3) & (fov < 70.0 + 1e-3)).all()
        eyes = np.array(
            [np.linalg.inv(v.reshape(4, 4).T)[:3, 3] for v in shard["views"]["view_matrix"]]
        )
        assert np.ptp(np.linalg.norm(eyes[:, :2], axis=1)) > 0.01  # distances differ per view
    manifest = read_manifest(out)
    source_manifest = read_manifest(reference_dataset)
    assert manifest["views_from"] == {"digest": source_manifest["digest"], "views_seed": 3}
    assert manifest["camera_ranges"] == RANGES.to_dict()
    assert manifest["totals"] == source_manifest["totals"]
    assert manifest["digest"] != source_manifest["digest"]
    assert verify_dataset(out)["ok"]


def test_a_reshoot_at_the_source_camera_renders_the_source_views(reference_dataset, tmp_path):
    """Placing the object at its recorded settled pose gives the frames the generator saw."""
    from grasp_env.dataset.runner import reshoot_dataset

    camera = read_manifest(reference_dataset)["camera"]
    fixed = CameraRanges(
        distance=(camera["distance"],) * 2,
        fov_deg=(camera["fov_deg"],) * 2,
        target_height=(camera["target_height"],) * 2,
    )
    reshoot_dataset(reference_dataset, tmp_path / "same", fixed, progress=False)
    source, new = _shards(reference_dataset), _shards(tmp_path / "same")
    checked = 0
    for name, shard in new.items():
        old, views = source[name]["views"], shard["views"]
        np.testing.assert_array_equal(views["mask"], old["mask"], err_msg=name)
        np.testing.assert_allclose(views["depth"], old["depth"], atol=1e-4, err_msg=name)
        rgb = np.abs(views["rgb"].astype(int) - old["rgb"])
        assert rgb.size == 0 or rgb.mean() < 0.5, name
        checked += len(views["scene"])
    assert checked >= 4


def test_a_reshoot_is_deterministic_and_resumes(reference_dataset, reshoot, tmp_path, shard_bytes):
    from grasp_env.dataset.runner import reshoot_dataset

    out, _ = reshoot
    again = tmp_path / "again"
    reshoot_dataset(reference_dataset, again, RANGES, views_seed=3, progress=False)
    assert shard_bytes(again) == shard_bytes(out)
    first = sorted((again / "shards").glob("*.h5"))[0]
    first.unlink()  # as if stopped before that unit
    result = reshoot_dataset(reference_dataset, again, RANGES, views_seed=3, progress=False)
    assert result["generated"] == 1 and shard_bytes(again) == shard_bytes(out)
    other = reshoot_dataset(
        reference_dataset, tmp_path / "seed4", RANGES, views_seed=4, progress=False
    )
    assert other["digest"] != result["digest"]


def test_a_reshoot_refuses_what_it_cannot_do(reference_dataset, reshoot, tmp_path):
    from grasp_env.dataset.runner import generate_dataset, reshoot_dataset

    out, _ = reshoot
    with pytest.raises(ValueError, match="another source, camera ranges or views seed"):
        reshoot_dataset(reference_dataset, out, RANGES, views_seed=5, progress=False)
    with pytest.raises(ValueError, match="itself a reshoot"):
        reshoot_dataset(out, tmp_path / "twice", RANGES, progress=False)
    with pytest.raises(ValueError, match="another folder"):
        reshoot_dataset(reference_dataset, reference_dataset, RANGES, progress=False)
    with pytest.raises(ValueError, match="views_seed"):
        reshoot_dataset(reference_dataset, tmp_path / "x", RANGES, views_seed=-1, progress=False)
    with pytest.raises(ValueError, match="CameraRanges"):
        reshoot_dataset(reference_dataset, tmp_path / "x", {"distance": (0.4, 0.9)}, progress=False)
    preset = read_manifest(reference_dataset)["preset"]
    path = tmp_path / "preset.json"
    path.write_text(json.dumps({**preset, "camera_ranges": RANGES.to_dict()}))
    with pytest.raises(ValueError, match="another preset or seed"):
        generate_dataset(path, out, progress=False)
    incomplete = tmp_path / "incomplete"
    incomplete.mkdir()
    manifest = read_manifest(reference_dataset)
    (incomplete / "manifest.json").write_text(json.dumps({**manifest, "complete": False}))
    with pytest.raises(ValueError, match="incomplete"):
        reshoot_dataset(incomplete, tmp_path / "y", RANGES, progress=False)


def test_a_partial_source_is_generated_by_objects_and_reshot_as_it_grows(
    tiny_preset_path, reference_dataset, reshoot, tmp_path
):
    """--objects generates a subset first; --allow-incomplete reshoots what is done, then more."""
    from grasp_env.dataset.runner import generate_dataset, reshoot_dataset

    objects = sorted({e["object"] for e in read_manifest(reference_dataset)["units"].values()})
    source = tmp_path / "source"
    first = generate_dataset(tiny_preset_path, source, objects=objects[:1], progress=False)
    assert not first["complete"] and {e["object"] for e in first["units"].values()} == {objects[0]}
    with pytest.raises(ValueError, match="allow_incomplete"):
        reshoot_dataset(source, tmp_path / "cams", RANGES, views_seed=3, progress=False)
    part = reshoot_dataset(
        source, tmp_path / "cams", RANGES, views_seed=3, progress=False, allow_incomplete=True
    )
    assert part["units"].keys() == first["units"].keys() and not part["complete"]
    assert part["views_from"] == {"preset_digest": first["preset_digest"], "views_seed": 3}
    generate_dataset(tiny_preset_path, source, progress=False)  # the source finishes
    grown = reshoot_dataset(
        source, tmp_path / "cams", RANGES, views_seed=3, progress=False, allow_incomplete=True
    )
    assert grown["complete"] and grown["generated"] == grown["n_units"] - len(part["units"])
    full, _ = reshoot  # the same views as a reshoot of the finished source, unit by unit
    ours, theirs = _shards(tmp_path / "cams"), _shards(full)
    assert ours.keys() == theirs.keys()
    for name, shard in ours.items():
        for key, array in theirs[name]["views"].items():
            np.testing.assert_array_equal(shard["views"][key], array, err_msg=f"{name} {key}")
    with pytest.raises(ValueError, match="objects must name"):
        generate_dataset(tiny_preset_path, tmp_path / "x", objects=["kettle_00"], progress=False)
    with pytest.raises(ValueError, match="not both"):
        generate_dataset(tiny_preset_path, tmp_path / "x", objects=objects, unit_ids=[0])


def test_the_cli_generates_a_subset_then_reshoots_it(
    tiny_preset_path, reference_dataset, tmp_path, capsys
):
    from vrgrasp.cli import main

    first = sorted({e["object"] for e in read_manifest(reference_dataset)["units"].values()})[0]
    source, cams = tmp_path / "source", tmp_path / "cams"
    args = ["dataset", "generate", "--preset", str(tiny_preset_path), "--out", str(source)]
    assert main([*args, "--objects", first, "--quiet"]) == 0  # the subset asked for is done
    assert main([*args, "--objects", "kettle_00", "--quiet"]) == 2
    assert "objects must name" in capsys.readouterr().err
    reshoot = ["dataset", "reshoot", str(source), "--out", str(cams), "--quiet"]
    assert main(reshoot) == 2
    assert "allow_incomplete" in capsys.readouterr().err
    assert main([*reshoot, "--allow-incomplete", "--distance", "0.4", "0.9"]) == 0
    manifest = read_manifest(cams)
    assert {e["object"] for e in manifest["units"].values()} == {first}
    assert manifest["camera_ranges"]["distance"] == [0.4, 0.9]
    defaults = CameraRanges()  # the flags not given keep CameraRanges' defaults
    assert manifest["camera_ranges"]["fov_deg"] == list(defaults.fov_deg)
    assert manifest["camera_ranges"]["target_height"] == list(defaults.target_height)
    assert manifest["camera_ranges"]["aim_offset"] == defaults.aim_offset
