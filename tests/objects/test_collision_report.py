"""collision_report: where a URDF's collision hulls leave its visual mesh (the pybullet mug)."""

import pathlib

import pybullet_data
import pytest
import trimesh

from grasp_env.objects.external import collision_report

DATA = pathlib.Path(pybullet_data.getDataPath())


def test_the_pybullet_mugs_body_hull_closes_the_cup():
    report = collision_report(DATA / "objects/mug.urdf")
    body, *handle = report["hulls"]
    assert len(handle) == 5  # six hulls: the cup's body and five along the handle
    # The body hull is the solid cylinder r 4.1 cm, h 10 cm (528 cm^3): its top closes the
    # cup, whose inner wall is 3.25 cm from the axis, so it strays 3 cm from any visual surface.
    assert body["volume_cm3"] == pytest.approx(521.3, abs=0.5)
    assert body["max_mm"] == pytest.approx(30.7, abs=1.0) and body["median_mm"] < 0.5
    assert all(h["max_mm"] < 5.0 for h in handle)  # the handle's hulls follow it within 5 mm
    assert report["max_mm"] == body["max_mm"] and report["visual_volume_cm3"] is None


def test_a_collision_model_drawn_as_its_own_visual_mesh_reports_no_gap(tmp_path):
    report = collision_report(DATA / "random_urdfs/001/001.urdf")
    assert report["max_mm"] == 0.0 and len(report["hulls"]) == 5
    assert report["visual_volume_cm3"] == pytest.approx(report["hull_volume_cm3"], rel=1e-3)
    # A closed cup as its own collision model: the hull of it closes the opening.
    cup = trimesh.creation.annulus(r_min=0.03, r_max=0.04, height=0.08)
    floor = trimesh.creation.cylinder(radius=0.04, height=0.005)
    floor.apply_translation([0.0, 0.0, -0.0375])  # at the bottom of the 8 cm wall
    cup = trimesh.util.concatenate([cup, floor])
    cup.export(tmp_path / "cup.obj")
    hull = trimesh.convex.convex_hull(cup.vertices)
    hull.export(tmp_path / "cup_col.obj")
    (tmp_path / "cup.urdf").write_text("""<robot name="cup"><link name="base">
  <inertial><mass value="0.2"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4"/></inertial>
  <visual><geometry><mesh filename="cup.obj"/></geometry></visual>
  <collision><geometry><mesh filename="cup_col.obj"/></geometry></collision>
</link></robot>""")
    report = collision_report(tmp_path / "cup.urdf", samples=8000)
    # The lid's centre is 3 cm from the wall; the sampled points come within a few mm of it.
    assert 25.0 < report["max_mm"] <= 30.0 + 0.1
