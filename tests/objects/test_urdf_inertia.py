"""Objects loaded from a URDF path simulate with an inertia a body of their size can have."""

import pathlib
import xml.etree.ElementTree as ET

import numpy as np
import pybullet
import pybullet_data
import pytest
import trimesh
from pybullet_utils.bullet_client import BulletClient

from grasp_env.objects import register_object, resolve_object
from grasp_env.objects.external import hull_inertia, plausible_inertia, sensible_inertia
from grasp_env.sim.bodies import BodyFactory

DATA = pathlib.Path(pybullet_data.getDataPath())
# The files' own inertias (kg m^2) and the hulls' at uniform density and the file's mass.
PYBULLET_FILES = {
    "duck_vhacd.urdf": ((1, 1, 1), (5.312e-05, 4.726e-05, 7.033e-05)),
    "teddy_vhacd.urdf": ((1, 1, 1), (5.636e-05, 2.760e-05, 6.301e-05)),
    "objects/mug.urdf": ((1, 1, 1), (1.3116e-03, 1.2325e-03, 8.931e-04)),
    "random_urdfs/000/000.urdf": ((1, 1, 0), (3.358e-04, 4.323e-05, 3.454e-04)),  # x 3 scaling
}


def _inertia(urdf: pathlib.Path) -> tuple[np.ndarray, np.ndarray]:
    element = ET.parse(urdf).getroot().find("link/inertial/inertia")
    diagonal = np.array([float(element.get(k)) for k in ("ixx", "iyy", "izz")])
    products = np.array([float(element.get(k, "0")) for k in ("ixy", "ixz", "iyz")])
    return diagonal, products


@pytest.mark.parametrize("name", PYBULLET_FILES)
def test_pybullet_data_files_get_their_hulls_inertia(name):
    path = DATA / name
    own, expected = PYBULLET_FILES[name]
    np.testing.assert_allclose(_inertia(path)[0], own)  # what the file says
    asset = resolve_object(str(path))
    assert asset.urdf_path != path and asset.urdf_path.is_file()  # a corrected copy is loaded
    diagonal, products = _inertia(asset.urdf_path)
    np.testing.assert_allclose(diagonal, expected, rtol=1e-3)
    assert not products.any() and plausible_inertia(diagonal, diagonal)
    np.testing.assert_allclose(sensible_inertia(path)[0], diagonal, rtol=1e-6)
    # Everything else is the file's: mass, centre of mass, friction, the same meshes.
    original, copy = ET.parse(path).getroot(), ET.parse(asset.urdf_path).getroot()
    for tag in ("link/inertial/mass", "link/inertial/origin", "link/contact/lateral_friction"):
        assert (original.find(tag) is None) == (copy.find(tag) is None)
        if original.find(tag) is not None:
            assert original.find(tag).attrib == copy.find(tag).attrib, tag
    assert copy.find("link/contact/inertia_scaling") is None  # applied, so dropped
    for kind in ("visual", "collision"):
        file = original.find(f"link/{kind}/geometry/mesh").get("filename")
        moved = copy.find(f"link/{kind}/geometry/mesh").get("filename")
        assert pathlib.Path(moved) == (path.parent / file).resolve()
    assert resolve_object(str(path)) is asset  # the same file resolves to the same asset


def test_the_simulated_body_carries_the_sensible_inertia():
    client = BulletClient(pybullet.DIRECT)
    try:
        factory = BodyFactory(client)
        for name, (_, expected) in PYBULLET_FILES.items():
            asset = resolve_object(str(DATA / name))
            body = factory.create(asset.urdf_path, (0.0, 0.0, 0.1), (0.0, 0.0, 0.0, 1.0))
            info = client.getDynamicsInfo(body, -1)
            assert info[0] == pytest.approx(asset.mass)
            np.testing.assert_allclose(info[2], expected, rtol=1e-3)
            np.testing.assert_allclose(info[3], asset.com, atol=1e-9)
    finally:
        client.disconnect()


def _box_urdf(tmp_path, inertia: str) -> pathlib.Path:
    mesh = trimesh.creation.box([0.04, 0.03, 0.05])
    mesh.export(tmp_path / "block.obj")
    urdf = tmp_path / "block.urdf"
    urdf.write_text(f"""<?xml version="1.0"?>
<robot name="block"><link name="base">
  <inertial><origin xyz="0 0 0"/><mass value="0.2"/><inertia {inertia}/></inertial>
  <visual><geometry><mesh filename="block.obj"/></geometry></visual>
  <collision><geometry><mesh filename="block.obj"/></geometry></collision>
</link></robot>""")
    return urdf


def test_a_bad_inertia_is_replaced_by_the_solid_boxs_and_a_good_one_kept(tmp_path):
    m, (a, b, c) = 0.2, (0.04, 0.03, 0.05)
    solid = m / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    bad = _box_urdf(tmp_path, 'ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="0"')
    np.testing.assert_allclose(hull_inertia(bad), solid, rtol=1e-9)
    asset = register_object("block_bad", bad)
    np.testing.assert_allclose(_inertia(asset.urdf_path)[0], solid, rtol=1e-6)
    (tmp_path / "good").mkdir()
    good = _box_urdf(tmp_path / "good", 'ixx="8e-5" ixy="0" ixz="0" iyy="9e-5" iyz="0" izz="6e-5"')
    assert register_object("block_good", good).urdf_path == good.resolve()  # its own is kept
    assert sensible_inertia(good)[1] == "file"


def test_plausible_inertia_rules():
    reference = np.array([5e-5, 6e-5, 4e-5])
    assert plausible_inertia(reference, reference)
    assert plausible_inertia(3 * reference, reference)  # a hollow or weighted body
    assert not plausible_inertia([1.0, 1.0, 0.0], reference)  # zero: infinite to Bullet
    assert not plausible_inertia([1.0, 1.0, 1.0], reference)  # 20,000 times too large
    assert not plausible_inertia([1e-4, 1e-5, 1e-5], reference)  # no body: ixx > iyy + izz
    assert not plausible_inertia([np.nan, 1e-5, 1e-5], reference)
    assert not plausible_inertia(reference / 20, reference)


def test_a_mesh_path_gets_its_solids_inertia(tmp_path):
    mesh = trimesh.creation.cylinder(radius=0.03, height=0.12, sections=64)
    mesh.export(tmp_path / "can.obj")
    asset = resolve_object(str(tmp_path / "can.obj"))
    m, r, h = asset.mass, 0.03, 0.12
    expected = [m * (3 * r * r + h * h) / 12] * 2 + [m * r * r / 2]
    np.testing.assert_allclose(_inertia(asset.urdf_path)[0], expected, rtol=0.01)
