"""Fixtures for the simulator tests: a plain box object that needs no asset build."""

import numpy as np
import pytest

BOX_SIZE = (0.05, 0.05, 0.10)


def write_box_urdf(directory, size=BOX_SIZE, mass=0.3, margin=0.001):
    """A box whose hull is shrunk by pybullet's 1 mm hull margin, like our objects' hulls."""
    sx, sy, sz = size
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (0, 1)], dtype=float)
    hull = corners * [sx / 2 - margin, sy / 2 - margin, sz - 2 * margin] + [0, 0, margin]
    faces = [
        (1, 3, 7),
        (1, 7, 5),
        (2, 6, 8),
        (2, 8, 4),
        (1, 2, 4),
        (1, 4, 3),
        (5, 7, 8),
        (5, 8, 6),
        (1, 5, 6),
        (1, 6, 2),
        (3, 4, 8),
        (3, 8, 7),
    ]
    obj = "o hull_0\n" + "".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in hull)
    obj += "".join(f"f {a} {b} {c}\n" for a, b, c in faces)
    (directory / "box.obj").write_text(obj)
    ixx = mass * (sy**2 + sz**2) / 12
    iyy = mass * (sx**2 + sz**2) / 12
    izz = mass * (sx**2 + sy**2) / 12
    urdf = f"""<?xml version="1.0"?><robot name="box"><link name="base">
<contact><lateral_friction value="0.6"/><spinning_friction value="0.001"/></contact>
<inertial><origin xyz="0 0 {sz / 2}"/><mass value="{mass}"/>
<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>
<visual><geometry><mesh filename="box.obj"/></geometry></visual>
<collision><geometry><mesh filename="box.obj"/></geometry></collision></link></robot>"""
    path = directory / "box.urdf"
    path.write_text(urdf)
    return path


@pytest.fixture(scope="session")
def box_urdf(tmp_path_factory):
    return write_box_urdf(tmp_path_factory.mktemp("box"))
