import json
import logging
import shutil

import numpy as np
import pytest

from grasp_env.objects import (
    UnknownObjectError,
    build_all,
    build_object,
    cache_dir,
    catalog,
    get_object,
    list_objects,
    load_mesh,
)


def test_cache_dir_honours_env(_tmp_cache):
    assert cache_dir() == _tmp_cache


def test_list_objects():
    assert len(list_objects()) == 101
    assert len(list_objects(split="test")) == 21
    assert len(list_objects(split="train")) == 80
    assert list_objects(category="mug", split="test") == ["mug_01", "mug_04", "mug_13"]
    assert len(list_objects(category="plate")) == 14
    with pytest.raises(ValueError, match="train"):
        list_objects(split="val")
    with pytest.raises(ValueError, match="teapot"):
        list_objects(category="vase")


def test_unknown_name_suggests_close_matches():
    with pytest.raises(KeyError, match="mug_03"):
        get_object("mug_3")
    with pytest.raises(UnknownObjectError, match="teapot_01"):
        get_object("teapto_01")


def test_build_writes_complete_entry(_tmp_cache):
    asset = get_object("cup_02")
    folder = _tmp_cache / "objects" / "cup_02"
    assert sorted(p.name for p in folder.iterdir()) == [
        "collision.obj",
        "meta.json",
        "object.urdf",
        "visual.obj",
    ]
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(".")]  # no temp dirs
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["split"] == asset.split == "test"
    assert meta["n_hulls"] == (folder / "collision.obj").read_text().count("\no hull_") + 1
    assert asset.urdf_path == folder / "object.urdf"
    assert 0.07 <= asset.height <= 0.12 and 0.03 <= asset.radius <= 0.05
    assert 0.05 <= asset.mass <= 1.0 and abs(asset.com[0]) < 1e-3
    assert 0 < asset.com[2] < asset.height
    urdf = asset.urdf_path.read_text()
    assert 'ixy="0"' in urdf and 'filename="collision.obj"' in urdf
    assert '<lateral_friction value="0.6"/>' in urdf
    mesh = load_mesh("cup_02")
    assert mesh.is_watertight and abs(mesh.bounds[0, 2]) < 1e-6


def test_reuse_corruption_and_recipe_change(_tmp_cache, monkeypatch, caplog):
    first = get_object("plate_03")
    collision = first.urdf_path.parent / "collision.obj"
    stamp = collision.stat().st_mtime_ns
    assert get_object("plate_03") == first and collision.stat().st_mtime_ns == stamp  # reused
    collision.write_text(collision.read_text()[:100])  # truncate
    with caplog.at_level(logging.WARNING, logger="grasp_env.objects.catalog"):
        again = get_object("plate_03")
    assert "sha256" in caplog.text and again == first
    assert collision.read_text().count("o hull_") > 10
    caplog.clear()
    monkeypatch.setattr(catalog, "recipe_hash", lambda category: "0" * 64)
    with caplog.at_level(logging.WARNING, logger="grasp_env.objects.catalog"):
        get_object("plate_03")
    assert "recipe_hash changed" in caplog.text
    meta = json.loads((first.urdf_path.parent / "meta.json").read_text())
    assert meta["recipe_hash"] == "0" * 64
    (first.urdf_path.parent / "meta.json").write_text("{not json")
    with caplog.at_level(logging.WARNING, logger="grasp_env.objects.catalog"):
        get_object("plate_03")
    assert "unreadable meta.json" in caplog.text
    assert not [p for p in (_tmp_cache / "objects").iterdir() if p.name.startswith(".")]


def test_an_entry_built_under_other_mesh_library_versions_is_rebuilt(monkeypatch, caplog):
    installed = catalog.mesh_library_versions()
    assert set(installed) == {"trimesh", "manifold3d", "coacd"}
    first = get_object("mug_03")
    meta_path = first.urdf_path.parent / "meta.json"
    assert json.loads(meta_path.read_text())["mesh_libraries"] == installed
    other = {**installed, "manifold3d": "4.0.0" if installed["manifold3d"] != "4.0.0" else "3.5.5"}
    monkeypatch.setattr(catalog, "_mesh_library_versions", lambda: tuple(other.items()))
    with caplog.at_level(logging.WARNING, logger="grasp_env.objects.catalog"):
        assert get_object("mug_03") == first
    assert "not the installed" in caplog.text  # rebuilt, and the log says why
    assert json.loads(meta_path.read_text())["mesh_libraries"] == other


def test_two_processes_rebuilding_one_entry_do_not_collide(monkeypatch):
    first = build_object("cup_02")
    folder = first.urdf_path.parent
    real_replace = catalog.os.replace
    calls = []

    def racing_replace(src, dst):  # the other process acts just before each of our moves
        calls.append(dst)
        if len(calls) == 1:  # it moved the old entry aside before us
            shutil.rmtree(folder)
        if len(calls) == 2:  # and put its rebuilt entry in place before us
            shutil.copytree(src, folder)
        return real_replace(src, dst)

    monkeypatch.setattr(catalog.os, "replace", racing_replace)
    again = build_object("cup_02", force=True)
    assert again == first and len(calls) == 2
    assert json.loads((folder / "meta.json").read_text())["name"] == "cup_02"
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(".")]


def test_build_all_and_force(_tmp_cache):
    assets = build_all(["bottle_00", "mug_00"], progress=False)
    assert [a.name for a in assets] == ["bottle_00", "mug_00"]
    stamp = assets[0].urdf_path.stat().st_mtime_ns
    build_object("bottle_00", force=True)
    assert assets[0].urdf_path.stat().st_mtime_ns >= stamp
    with pytest.raises(ValueError):
        build_all(["nope_00"], progress=False)


def test_build_time_under_a_second():
    import time

    from grasp_env.objects import build_geometry

    t = time.perf_counter()
    build_geometry("teapot", 5)
    assert time.perf_counter() - t < 1.0


def test_urdf_loads_in_pybullet():
    pybullet = pytest.importorskip("pybullet")
    asset = get_object("mug_02")
    meta = json.loads((asset.urdf_path.parent / "meta.json").read_text())
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(asset.urdf_path), physicsClientId=client)
        shapes = pybullet.getCollisionShapeData(body, -1, physicsClientId=client)
        assert len(shapes) >= 1
        mass = pybullet.getDynamicsInfo(body, -1, physicsClientId=client)[0]
        assert mass == pytest.approx(meta["mass"], rel=1e-5)
        _, orn = pybullet.getBasePositionAndOrientation(body, physicsClientId=client)
        assert np.allclose(orn, [0, 0, 0, 1], atol=1e-6)  # diagonal inertia: frame not rotated
    finally:
        pybullet.disconnect(client)
