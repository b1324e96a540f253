"""The outcome networks' one interface: encode once, score poses; what differs is asked of them."""

import numpy as np
import pytest
import torch

from critic.batches import outcome_batch, usable_scenes
from critic.inputs import CROP_SHAPE, CropBox
from critic.models import OUTCOME_KINDS, OutcomeConfig, OutcomeNet, build_outcome
from grasp_env.gripper import GripperConfig


@pytest.fixture(scope="module")
def batch(train_scenes):
    scene = int(usable_scenes(train_scenes, (15.0, 45.0))[0])
    views = train_scenes.views_of(scene, (15.0, 45.0))[:2]
    grasps = np.stack([train_scenes.grasps_of(scene)[:5]] * 2)
    return outcome_batch(train_scenes, views, grasps)


@pytest.mark.parametrize("kind", OUTCOME_KINDS)
def test_encode_once_then_score_equals_the_forward_pass(kind, batch):
    torch.manual_seed(0)
    net = build_outcome(OutcomeConfig(kind=kind)).eval()
    assert isinstance(net, OutcomeNet)
    with torch.no_grad():
        encoding = net.encode(batch["views"])
        logits = net.score(encoding, batch["position"], batch["rotation"])
        assert logits.shape == (2, 5)
        assert torch.equal(logits, net(batch["views"], batch["position"], batch["rotation"]))
        # per-pose: scoring a subset of the poses gives the same logits for them
        part = net.score(encoding, batch["position"][:, 1:3], batch["rotation"][:, 1:3])
        assert torch.allclose(part, logits[:, 1:3], atol=1e-6)


def test_what_the_networks_differ_in_is_asked_of_them(batch):
    baseline = build_outcome(OutcomeConfig(kind="baseline"))
    with pytest.raises(ValueError, match="no shape network"):
        baseline.occupancy(baseline.encode(batch["views"]))
    with pytest.raises(ValueError, match="reads no shape network"):
        baseline.load_shape({})
    assert len(baseline.parameter_groups(1e-3, False, 0.1)) == 1

    ga = build_outcome(OutcomeConfig(kind="geometry-aware"))
    with torch.no_grad():
        occupancy = ga.occupancy(ga.encode(batch["views"]))
    assert occupancy.shape == (2, 32, 32, 32) and 0.0 <= float(occupancy.min()) <= 1.0
    frozen = ga.parameter_groups(1e-3, fine_tune=False, shape_lr_scale=0.1)
    assert len(frozen) == 1 and not any(p.requires_grad for p in ga.shape.parameters())
    ga.train()
    assert not ga.shape.training and ga.head.training  # a frozen shape network stays in eval
    tuned = ga.parameter_groups(1e-3, fine_tune=True, shape_lr_scale=0.1)
    assert [g.get("lr") for g in tuned] == [None, pytest.approx(1e-4)]
    ga.train()
    assert ga.shape.training


def test_the_crop_box_derives_from_the_gripper():
    # the default gripper gives the box the shipped critics were trained with
    assert CropBox.for_gripper(GripperConfig()) == CropBox((0.024, 0.12, 0.08), -0.005)
    assert OutcomeConfig().crop == CropBox((0.024, 0.12, 0.08), -0.005)
    small = CropBox.for_gripper(GripperConfig(max_opening=0.06, finger_width=0.015))
    assert small.extent_m[:2] == (0.017, 0.07)
    assert CROP_SHAPE == (4, 8, 6)
    wide = OutcomeConfig(crop_side_margin_m=0.013).crop  # 48 mm across: the palm and beyond
    assert wide == CropBox((0.048, 0.12, 0.08), -0.005)
    for bad in (-0.001, 0.06, "0.01"):
        with pytest.raises(ValueError, match=r"crop_side_margin_m must be metres in \[0, 0.05\]"):
            OutcomeConfig(crop_side_margin_m=bad)


def test_weights_from_before_the_crop_margin_load_with_the_old_box():
    from critic.api import outcome_config
    from critic.checkpoint import config_to_dict

    recorded = config_to_dict(OutcomeConfig())
    del recorded["crop_side_margin_m"]  # as every file written before the field existed
    assert outcome_config({"model_config": recorded}) == OutcomeConfig()
    wide = config_to_dict(OutcomeConfig(crop_side_margin_m=0.013))
    assert outcome_config({"model_config": wide}).crop.extent_m[0] == pytest.approx(0.048)
