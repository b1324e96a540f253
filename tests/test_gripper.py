"""GripperConfig is data: pybullet-free, validated, derived widths, a JSON round trip."""

import json
import subprocess
import sys

import pytest

from grasp_env.gripper import GRASP_WIDTH_MARGIN, LIMITS, GripperConfig


def test_importing_the_gripper_and_outcomes_never_imports_pybullet():
    code = (
        "import sys; import grasp_env.gripper, grasp_env.outcomes, grasp_env; "
        "from grasp_env import GripperConfig, OUTCOMES; GripperConfig(max_opening=0.06); "
        "assert 'pybullet' not in sys.modules, 'pybullet was imported'; print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_one_class_and_one_outcome_table_everywhere():
    import grasp_env
    import grasp_env.sim
    import grasp_env.sim.gripper
    import grasp_env.trial
    from grasp_env.outcomes import OUTCOMES

    assert grasp_env.GripperConfig is grasp_env.sim.GripperConfig is GripperConfig
    assert grasp_env.sim.gripper.GripperConfig is GripperConfig
    assert grasp_env.OUTCOMES is grasp_env.sim.OUTCOMES is grasp_env.trial.OUTCOMES
    assert OUTCOMES == ("success", "collision", "empty", "dropped")


def test_max_grasp_width_is_the_demonstrators_095_for_the_default_gripper():
    assert GripperConfig().max_grasp_width == 0.095  # exactly: what the data was made with
    assert GRASP_WIDTH_MARGIN == 0.015
    assert GripperConfig(max_opening=0.06).max_grasp_width == 0.045
    assert GripperConfig(max_opening=0.15).max_grasp_width == 0.135
    assert GripperConfig(max_opening=0.085).max_grasp_width == 0.07


def test_derived_lengths():
    g = GripperConfig(max_opening=0.08, finger_thickness=0.01, finger_length=0.04)
    assert g.stroke == pytest.approx(0.04)
    assert g.outer_width == pytest.approx(0.10)
    assert g.palm_face_z == pytest.approx(-0.02)


@pytest.mark.parametrize("opening", [0.06, 0.085, 0.11, 0.14, 0.15])
def test_openings_from_6_to_15_cm_are_accepted(opening):
    assert GripperConfig(max_opening=opening).max_opening == opening


@pytest.mark.parametrize(
    "change, match",
    [
        ({"max_opening": 0.059}, r"max_opening must be in \[0.06, 0.15\] metres, got 0.059"),
        ({"max_opening": 0.151}, r"max_opening must be in \[0.06, 0.15\]"),
        ({"finger_length": 0.005}, r"finger_length must be in \[0.02, 0.1\]"),
        ({"finger_width": 0.2}, r"finger_width must be in \[0.005, 0.05\]"),
        ({"finger_thickness": 0.0}, r"finger_thickness must be in \[0.003, 0.03\]"),
        ({"palm_width": -0.03}, "palm_width"),
        ({"grip_force": float("nan")}, "grip_force must be finite"),
        ({"palm_mass": 0.0}, "palm_mass must be > 0"),
        ({"pad_friction": -1.0}, "pad_friction must be > 0"),
        ({"pad_spinning_friction": -0.001}, "pad_spinning_friction must be >= 0"),
        ({"hold_force": "600"}, "hold_force must be a real number, got '600'"),
        ({"max_opening": True}, "max_opening must be a real number"),
    ],
)
def test_out_of_range_values_raise_value_error(change, match):
    with pytest.raises(ValueError, match=match):
        GripperConfig(**change)


def test_every_length_has_limits_that_hold_the_default():
    default = GripperConfig()
    for name, (low, high) in LIMITS.items():
        assert low <= getattr(default, name) <= high, name
    assert GripperConfig(pad_spinning_friction=0).pad_spinning_friction == 0.0


def test_json_round_trip_and_unknown_keys_refused():
    g = GripperConfig(max_opening=0.06, finger_length=0.04, finger_width=0.02, grip_force=30)
    data = json.loads(json.dumps(g.to_dict()))
    assert data["max_opening"] == 0.06 and data["grip_force"] == 30.0
    assert isinstance(data["grip_force"], float)  # ints are stored as floats
    assert GripperConfig.from_dict(data) == g
    assert set(data) == set(GripperConfig().to_dict())
    assert GripperConfig.from_dict({}) == GripperConfig()
    assert GripperConfig.from_dict({"max_opening": 0.15}).max_opening == 0.15
    with pytest.raises(ValueError, match=r"unknown GripperConfig key\(s\) \['pad_length'\]"):
        GripperConfig.from_dict({**data, "pad_length": 0.02})
    with pytest.raises(ValueError, match="JSON object"):
        GripperConfig.from_dict([0.11])
    with pytest.raises(ValueError, match="max_opening"):
        GripperConfig.from_dict({"max_opening": 0.05})


def test_urdf_follows_the_config():
    pytest.importorskip("pybullet")
    from grasp_env.sim.gripper import gripper_urdf

    text = gripper_urdf(GripperConfig(max_opening=0.06))
    assert text.count('<limit lower="0" upper="0.030000"') == 2  # one stroke per finger
    assert '<origin xyz="0 0.034000 0"' in text  # right finger: half opening + half thickness
