import pytest
import trimesh

from grasp_env.objects import (
    catalog,
    get_object,
    list_objects,
    load_mesh,
    register_object,
    resolve_object,
)


@pytest.fixture(autouse=True)
def _clean_registry():
    yield
    catalog._REGISTRY.clear()
    catalog._URDF_MESH_SCALE.clear()


@pytest.fixture
def box_obj(tmp_path):
    path = tmp_path / "toy_box.obj"
    mesh = trimesh.creation.box([0.04, 0.03, 0.05])
    mesh.apply_translation([0.3, -0.2, 0.1])  # off-centre on purpose
    mesh.export(path)
    return path


def test_register_mesh(box_obj):
    asset = register_object("toy", box_obj)
    assert asset.category == "custom" and asset.split == "custom"
    assert asset.urdf_path.is_file() and asset.visual_mesh_path.is_file()
    assert asset.mass == pytest.approx(1000 * 0.04 * 0.03 * 0.05, rel=1e-3)
    assert asset.height == pytest.approx(0.05, abs=1e-6)
    mesh = load_mesh("toy")
    assert abs(mesh.bounds[0, 2]) < 1e-9 and abs(mesh.bounds[:, :2].mean()) < 1e-9
    assert get_object("toy") is asset
    assert "toy" in list_objects() and "toy" in list_objects(category="custom")
    assert "toy" not in list_objects(split="train")
    assert "hull_0" in (asset.urdf_path.parent / "collision.obj").read_text()
    again = register_object("toy", box_obj)  # cached by file hash
    assert again == asset


def test_register_with_mass_and_scale(tmp_path):
    path = tmp_path / "big.stl"
    trimesh.creation.box([40.0, 30.0, 50.0]).export(path)  # millimetres
    asset = register_object("big", path, mass=0.3, scale=0.001, category="toys")
    assert asset.mass == pytest.approx(0.3) and asset.height == pytest.approx(0.05, abs=1e-6)
    assert list_objects(category="toys") == ["big"]


def test_register_errors(tmp_path, box_obj):
    with pytest.raises(ValueError, match="no such file"):
        register_object("x", tmp_path / "missing.obj")
    bad = tmp_path / "thing.txt"
    bad.write_text("hello")
    with pytest.raises(ValueError, match="unsupported file type"):
        register_object("x", bad)
    huge = tmp_path / "huge.obj"
    trimesh.creation.box([2.0, 1.0, 1.0]).export(huge)
    with pytest.raises(ValueError, match="metres"):
        register_object("huge", huge)
    with pytest.raises(ValueError, match="built-in"):
        register_object("mug_03", box_obj)
    with pytest.raises(ValueError, match="name"):
        register_object("bad name", box_obj)
    empty = tmp_path / "empty.obj"
    empty.write_text("v 0 0 0\n")
    with pytest.raises(ValueError):
        register_object("empty", empty)


def test_register_urdf_in_place(tmp_path, box_obj):
    urdf = tmp_path / "widget.urdf"
    urdf.write_text(f"""<?xml version="1.0"?>
<robot name="widget"><link name="base">
  <inertial><origin xyz="0 0 0.02"/><mass value="0.2"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  <visual><geometry><mesh filename="{box_obj.name}"/></geometry></visual>
  <collision><geometry><mesh filename="{box_obj.name}"/></geometry></collision>
</link></robot>""")
    asset = resolve_object(str(urdf))
    assert asset.name == "widget" and asset.urdf_path == urdf.resolve()
    assert asset.mass == 0.2 and asset.com == (0.0, 0.0, 0.02)
    assert resolve_object(str(urdf)) is asset
    assert resolve_object("widget") is asset


def test_resolve_builtin_and_unknown():
    assert resolve_object("bowl_00").name == "bowl_00"
    with pytest.raises(KeyError):
        resolve_object("/no/such/file.obj")


@pytest.mark.parametrize("name", ["kettle\n", "kettle\nmug", "_kettle", "ket tle", "a/b", "..", ""])
def test_object_names_are_matched_whole(box_obj, name):
    with pytest.raises(ValueError, match="letters, digits and _.-"):
        register_object(name, box_obj)
    assert name not in catalog._REGISTRY


def test_object_names_have_a_maximum_length(box_obj):
    from grasp_env.objects import MAX_NAME_LENGTH

    with pytest.raises(ValueError, match=f"at most {MAX_NAME_LENGTH} characters, got 300"):
        register_object("k" * 300, box_obj)
    name = "k" * MAX_NAME_LENGTH  # the longest name still makes cache files
    assert register_object(name, box_obj).name == name


def test_a_urdf_whose_hulls_stray_from_its_surface_warns_once(tmp_path, box_obj):
    import pathlib
    import warnings

    import pybullet_data

    from grasp_env.objects import COLLISION_WARN_MM, CollisionMismatchWarning

    mug = pathlib.Path(pybullet_data.getDataPath()) / "objects" / "mug.urdf"
    with pytest.warns(CollisionMismatchWarning) as caught:
        register_object("pb_mug_copy", mug)
    (message,) = [str(w.message) for w in caught]
    assert "30.7 mm" in message and f"more than {COLLISION_WARN_MM:g} mm" in message
    assert "collision_report" in message and "docs/own_objects.md" in message
    assert caught[0].filename == __file__  # pointed at the caller of register_object
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per file and process: no second warning
        register_object("pb_mug_again", mug)
        # A URDF whose collision model is its visual mesh says nothing.
        obj = box_obj
        (tmp_path / "box.urdf").write_text(f"""<robot name="box"><link name="base">
  <inertial><mass value="0.2"/><inertia ixx="8e-5" iyy="9e-5" izz="6e-5"/></inertial>
  <visual><geometry><mesh filename="{obj}"/></geometry></visual>
  <collision><geometry><mesh filename="{obj}"/></geometry></collision>
</link></robot>""")
        register_object("quiet_box", tmp_path / "box.urdf")
