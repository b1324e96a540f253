"""grasp_env.rgbd's scene mode on VRGraspClutter-v0's own frames, against the true segmentation.

Every frame is the env's observation handed over as a driver would (`to_opencv`: uint16
millimetres, OpenCV K and pose) and rebuilt with ``mode="scene"``. The truth is the env's
``segmentation``. A true *region* is an 8-connected region of the true mask: the objects in one
region touch or overlap in the image, so the scene mode's contract is one segment per region,
not per object.

Measured on seeds 0-9 of 3 Kuka test objects, packed and pile (20 frames, the env's drawn
elevations 15-60 degrees), objects with at least `MIN_VISIBLE` pixels:

- clean: the predicted mask agrees with the true mask on 99.62-100 % of the pixels; the
  number of segments equals the number of true regions in every frame; an object alone in its
  region is matched with IoU 0.943-1.0 (mean 0.99), and every region by one segment with IoU
  0.943-1.0. What is lost is each object's foot: its lowest ``min_height`` (5 mm) reads as
  table. The bounds (99.5 %, IoU 0.9) leave that margin and no more than a few pixels' slack.
- with `DepthNoise()` (D435-like axial noise, holes at edges and grazing angles): agreement
  98.76-99.54 % (the truth's mask keeps the holes), isolated objects IoU 0.863-0.968, each
  object's pixels 0.787-1.0 in one segment, every segment at least 99.8 % on objects (no
  segment of noise); holes along an occluding edge can split a region in two (2 of the 20
  frames). Bounds: 98 %, IoU 0.8, coverage 0.7, 90 % on objects.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from scipy import ndimage

import grasp_env  # noqa: F401  (registers the envs)
from grasp_env.depth_noise import DepthNoise
from grasp_env.envs.clutter_rounds import MAX_OBJECTS
from grasp_env.rgbd import (
    MAX_SEGMENTS,
    SEGMENTATION_MODES,
    TableSegmentation,
    observation_from_rgbd,
    to_opencv,
)

SEEDS = range(10)
MIN_VISIBLE = 50  # pixels: an object showing fewer (a sliver behind another) is not scored
MIN_REGION = 17  # pixels: TableSegmentation's default min_blob_fraction (0.1 %) of 128 x 128
TOUCH_GAP = 0.008  # metres between 3D points of adjacent pixels of two objects: contact
EIGHT = np.ones((3, 3), dtype=bool)


@pytest.fixture(scope="module")
def env():
    env = gym.make("VRGraspClutter-v0", split="kuka-test", num_objects=3)
    yield env
    env.close()


def _rounds(env, depth_noise: DepthNoise | None = None) -> dict[str, list[dict]]:
    """{scene: the first observation of each seed's round}."""
    return {
        scene: [
            env.reset(seed=seed, options={"scene": scene, "depth_noise": depth_noise})[0]
            for seed in SEEDS
        ]
        for scene in ("packed", "pile")
    }


@pytest.fixture(scope="module")
def clean(env):
    return _rounds(env)


@pytest.fixture(scope="module")
def noisy(env):
    return _rounds(env, DepthNoise())


def _scene(obs: dict, **kwargs) -> dict:
    return observation_from_rgbd(*to_opencv(obs), mode="scene", **kwargs)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def _compare(obs: dict, rebuilt: dict) -> dict:
    """Score a rebuilt frame against the env's true segmentation."""
    true, pred = obs["segmentation"][..., 0], rebuilt["segmentation"][..., 0]
    regions, count = ndimage.label(true > 0, structure=EIGHT)
    region_sizes = np.bincount(regions.ravel(), minlength=count + 1)
    objects = []
    for oid in np.unique(true[true > 0]):
        pixels = true == oid
        if pixels.sum() < MIN_VISIBLE:
            continue
        ids, counts = np.unique(pred[pixels], return_counts=True)
        counts[ids == 0] = 0
        best = int(ids[np.argmax(counts)])
        region = regions == np.bincount(regions[pixels]).argmax()
        objects.append(
            {
                "id": int(oid),
                "segment": best,
                "coverage": counts.max() / pixels.sum(),
                "alone": np.unique(true[region]).size == 1,
                "iou_object": _iou(pred == best, pixels),
                "iou_region": _iou(pred == best, region),
                "region": int(np.bincount(regions[pixels]).argmax()),
            }
        )
    return {
        "agreement": float(((pred > 0) == (true > 0)).mean()),
        "regions": int((region_sizes[1:] >= MIN_REGION).sum()),
        "segments": int(pred.max()),
        "objects": objects,
    }


def _world_points(obs: dict) -> np.ndarray:
    """(H, W, 3) world points of every pixel, from the observation's OpenCV frame."""
    _, _, K, cam_to_world = to_opencv(obs)
    z = obs["depth"][..., 0].astype(np.float64)
    i, j = np.mgrid[0 : z.shape[0], 0 : z.shape[1]]
    cam = np.stack([(j - K[0, 2]) * z / K[0, 0], (i - K[1, 2]) * z / K[1, 1], z], axis=-1)
    return cam @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]


_NEIGHBOURS = [  # (this pixel, its right / lower / lower-right / lower-left neighbour)
    ((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
    ((slice(None, -1), slice(None)), (slice(1, None), slice(None))),
    ((slice(None, -1), slice(None, -1)), (slice(1, None), slice(1, None))),
    ((slice(None, -1), slice(1, None)), (slice(1, None), slice(None, -1))),
]


def _adjacent_pairs(obs: dict) -> dict[tuple[int, int], float]:
    """{(id, id'): the least 3D gap, metres, between 8-adjacent pixels of the two objects}."""
    true, points = obs["segmentation"][..., 0], _world_points(obs)
    gaps: dict[tuple[int, int], float] = {}
    for here, there in _NEIGHBOURS:
        a, b = true[here], true[there]
        border = (a > 0) & (b > 0) & (a != b)
        gap = np.linalg.norm(points[here][border] - points[there][border], axis=1)
        for x, y, g in zip(a[border], b[border], gap, strict=True):
            key = (int(min(x, y)), int(max(x, y)))
            gaps[key] = min(gaps.get(key, np.inf), float(g))
    return gaps


# ---------------------------------------------------------------------------------------------
# The observation


def test_scene_mode_returns_the_clutter_observation(clean, env):
    obs = clean["packed"][4]  # three objects apart, at 60 degrees
    rebuilt = _scene(obs)
    assert list(rebuilt) == list(obs)  # the env's keys, in its order
    for key, value in obs.items():
        assert rebuilt[key].shape == value.shape and rebuilt[key].dtype == value.dtype, key
    assert env.observation_space.contains(rebuilt)
    np.testing.assert_array_equal(rebuilt["rgb"], obs["rgb"])
    np.testing.assert_array_equal(rebuilt["mask"], (rebuilt["segmentation"] > 0).astype(np.uint8))
    for key in ("view_matrix", "projection_matrix"):
        np.testing.assert_allclose(rebuilt[key], obs[key], atol=1e-5, rtol=0)
    assert sorted(np.unique(rebuilt["segmentation"]).tolist()) == [0, 1, 2, 3]
    # Deterministic: the same frame gives the same segments.
    again = _scene(obs)
    for key in rebuilt:
        np.testing.assert_array_equal(again[key], rebuilt[key])
    # Object mode (the default) refuses the same frame, and points to the scene mode.
    with pytest.raises(ValueError, match=r"found 3 objects above the table .*mode='scene'"):
        observation_from_rgbd(*to_opencv(obs))


def test_max_segments_is_the_envs_object_count():
    assert MAX_SEGMENTS == MAX_OBJECTS
    assert SEGMENTATION_MODES == ("object", "scene")


# ---------------------------------------------------------------------------------------------
# Against the true segmentation


def test_segments_match_the_true_objects(clean):
    scored, alone = 0, 0
    for scene, frames in clean.items():
        for seed, obs in zip(SEEDS, frames, strict=True):
            result = _compare(obs, _scene(obs))
            where = f"{scene} seed {seed}: {result}"
            assert result["agreement"] > 0.995, where
            assert result["segments"] == result["regions"], where  # one segment per region
            by_region: dict[int, set[int]] = {}
            for record in result["objects"]:
                scored += 1
                assert record["iou_region"] > 0.9, where
                if record["alone"]:
                    alone += 1
                    assert record["iou_object"] > 0.9, where
                by_region.setdefault(record["region"], set()).add(record["segment"])
            # The objects of one true region are one segment, distinct regions distinct ones.
            assert all(len(segments) == 1 for segments in by_region.values()), where
            firsts = [next(iter(segments)) for segments in by_region.values()]
            assert len(set(firsts)) == len(firsts), where
    assert scored >= 50 and alone >= 15  # measured: 60 objects scored, 16 alone


def test_touching_objects_merge_into_one_segment(clean):
    """Objects in contact (3D gap under TOUCH_GAP across their image border) are one segment.

    So are objects that only overlap in the image (one in front of another, apart on the
    table): the segments are connected regions of the image, not instances.
    """
    touching, overlapping = 0, 0
    for scene, frames in clean.items():
        for seed, obs in zip(SEEDS, frames, strict=True):
            pred = _scene(obs)["segmentation"][..., 0]
            true = obs["segmentation"][..., 0]
            for (a, b), gap in _adjacent_pairs(obs).items():
                segments = np.unique(pred[(true == a) | (true == b)])
                segments = segments[segments > 0]
                assert segments.size == 1, f"{scene} seed {seed}: objects {a}, {b}: {segments}"
                if gap < TOUCH_GAP:
                    touching += 1
                else:
                    overlapping += 1
    # Measured: 5 pairs in contact (all in piles, gaps 4.2-5.5 mm: one pixel's footprint),
    # 24 overlapping in the image only (packed objects are placed apart, 15-80 mm).
    assert touching >= 4 and overlapping >= 15


def test_noisy_depth_within_looser_bounds(noisy):
    scored, alone = 0, 0
    for scene, frames in noisy.items():
        for seed, obs in zip(SEEDS, frames, strict=True):
            rebuilt = _scene(obs)
            result = _compare(obs, rebuilt)
            where = f"{scene} seed {seed}: {result}"
            assert result["agreement"] > 0.98, where
            # Noise adds no segment of its own (specks are dropped); a hole along an
            # occluding edge may split a region in two.
            assert result["regions"] <= result["segments"] <= result["regions"] + 1, where
            pred, true = rebuilt["segmentation"][..., 0], obs["segmentation"][..., 0]
            for sid in range(1, result["segments"] + 1):
                assert (true[pred == sid] > 0).mean() > 0.9, where  # on an object
            for record in result["objects"]:
                scored += 1
                assert record["coverage"] > 0.7, where
                if record["alone"]:
                    alone += 1
                    assert record["iou_object"] > 0.8, where
    assert scored >= 50 and alone >= 15


# ---------------------------------------------------------------------------------------------
# Sizes, order, specks and an empty table, on a table-only frame with raised patches


@pytest.fixture(scope="module")
def tabletop(clean):
    """A 60-degree frame with its objects erased: (rgb, depth mm, K, cam_to_world, raise)."""
    obs = clean["packed"][4]
    rgb, depth_mm, K, cam_to_world = to_opencv(obs)
    table = np.where(obs["mask"][..., 0] > 0, 0, depth_mm).astype(np.uint16)
    eye_height = cam_to_world[2, 3]

    def raised(patches: list[tuple[int, int, int]], height: float = 0.01) -> np.ndarray:
        """The table with square patches (row, column, side) lifted `height` metres."""
        depth = table.astype(np.float64)
        for row, col, side in patches:
            window = depth[row : row + side, col : col + side]
            assert (window > 0).all()  # on the table
            window *= 1.0 - height / eye_height  # the same ray, `height` above z = 0
        return np.round(depth).astype(np.uint16)

    return rgb, table, K, cam_to_world, raised


def test_an_empty_table_gives_no_segment(tabletop):
    rgb, table, K, pose, _ = tabletop
    obs = observation_from_rgbd(rgb, table, K, pose, mode="scene")
    assert obs["segmentation"].dtype == np.int32 and not obs["segmentation"].any()
    assert not obs["mask"].any()
    with pytest.raises(ValueError, match="no object above the table plane"):
        observation_from_rgbd(rgb, table, K, pose)  # object mode wants one


def test_segments_are_numbered_by_size_and_specks_dropped(tabletop):
    rgb, _, K, pose, raised = tabletop
    # 25-pixel squares at rows 10 and 110 (equal sizes: the upper one first), 36 pixels at row
    # 60, and a 16-pixel speck: under min_blob_fraction's 17 pixels (0.1 % of 128 x 128).
    patches = [(110, 20, 5), (10, 100, 5), (60, 5, 6), (110, 100, 4)]
    depth = raised(patches)
    seg = observation_from_rgbd(rgb, depth, K, pose, mode="scene")["segmentation"][..., 0]
    assert seg.max() == 3
    assert (seg[60:66, 5:11] == 1).all() and (seg == 1).sum() == 36
    assert (seg[10:15, 100:105] == 2).all() and (seg == 2).sum() == 25
    assert (seg[110:115, 20:25] == 3).all() and (seg == 3).sum() == 25
    assert not seg[110:114, 100:104].any()  # the speck
    coarse = TableSegmentation(min_blob_fraction=0.002)  # 33 pixels
    seg = observation_from_rgbd(rgb, depth, K, pose, mode="scene", segmentation=coarse)[
        "segmentation"
    ][..., 0]
    assert seg.max() == 1 and (seg == 1).sum() == 36
    # A patch 4 mm up is under min_height (5 mm): table.
    low = raised([(60, 5, 6)], height=0.004)
    assert not observation_from_rgbd(rgb, low, K, pose, mode="scene")["segmentation"].any()


def test_more_segments_than_the_env_holds_raise(tabletop):
    rgb, _, K, pose, raised = tabletop
    patches = [(8 + 10 * (k // 6), 10 + 20 * (k % 6), 5) for k in range(MAX_SEGMENTS + 1)]
    with pytest.raises(ValueError, match=r"found 11 regions above the table plane .*10 object"):
        observation_from_rgbd(rgb, raised(patches), K, pose, mode="scene")
    seg = observation_from_rgbd(rgb, raised(patches[:MAX_SEGMENTS]), K, pose, mode="scene")
    assert seg["segmentation"].max() == MAX_SEGMENTS


# ---------------------------------------------------------------------------------------------
# A label image of one's own, and bad input


def test_a_given_label_image_is_kept(clean):
    obs = clean["pile"][1]  # objects in contact: one region
    rgb, depth, K, pose = to_opencv(obs)
    rebuilt = observation_from_rgbd(rgb, depth, K, pose, mask=obs["segmentation"], mode="scene")
    np.testing.assert_array_equal(rebuilt["segmentation"], obs["segmentation"])
    np.testing.assert_array_equal(rebuilt["mask"], obs["mask"])
    as_uint8 = obs["segmentation"][..., 0].astype(np.uint8)
    rebuilt = observation_from_rgbd(rgb, depth, K, pose, mask=as_uint8, mode="scene")
    assert rebuilt["segmentation"].dtype == np.int32
    np.testing.assert_array_equal(rebuilt["segmentation"], obs["segmentation"])


def test_bad_mode_and_label_images_raise(clean):
    obs = clean["packed"][4]
    rgb, depth, K, pose = to_opencv(obs)
    labels = obs["segmentation"][..., 0]
    for mode in ("scenes", "", None, 1):
        with pytest.raises(ValueError, match=r"mode must be one of \('object', 'scene'\)"):
            observation_from_rgbd(rgb, depth, K, pose, mode=mode)
    with pytest.raises(ValueError, match="label image: integer segment ids"):
        observation_from_rgbd(rgb, depth, K, pose, mask=labels.astype(np.float32), mode="scene")
    for bad in (labels + 10, labels - 1):
        with pytest.raises(ValueError, match=r"segment ids must be in 0\.\.10"):
            observation_from_rgbd(rgb, depth, K, pose, mask=bad, mode="scene")
    blind = depth.copy()
    blind[labels == 2] = 0
    with pytest.raises(ValueError, match=r"segment\(s\) \[2\] has a depth reading"):
        observation_from_rgbd(rgb, blind, K, pose, mask=labels, mode="scene")
    with pytest.raises(ValueError, match="segment 1 fills the frame"):
        observation_from_rgbd(rgb, depth, K, pose, mask=np.ones_like(labels), mode="scene")
    with pytest.raises(ValueError, match="share one"):
        observation_from_rgbd(rgb, depth, K, pose, mask=labels[:, :100], mode="scene")
