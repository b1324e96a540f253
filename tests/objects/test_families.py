"""The objects beyond tableware: the procedural families, Kuka's random_urdfs, the eval-only
pybullet_data objects, their names and splits; and that the 101 tableware objects did not move.

The default suite checks three objects per family (one of each size class) and a few
pybullet_data objects; `test_every_family_object` and `test_every_kuka_object` (slow) check all.
"""

import hashlib
import json
import re

import numpy as np
import pytest
import trimesh

import grasp_env
from grasp_env.grasps import gripper_rotation
from grasp_env.gripper import GripperConfig
from grasp_env.objects import (
    CATEGORIES,
    COLLISION_MARGIN,
    DIVERSE_CATEGORIES,
    DIVERSE_FAMILIES,
    EVAL_ONLY_OBJECTS,
    FAMILY_COUNTS,
    OBJECT_SPLITS,
    TRAINING_SPLITS,
    UnknownObjectError,
    build_family_geometry,
    build_object,
    convex,
    get_object,
    list_objects,
    load_mesh,
    recipe_hash,
    register_object,
    resolve_object,
    split_of,
)
from grasp_env.objects.diverse import diverse_names
from grasp_env.objects.external import external_geometry
from grasp_env.objects.families import SIZE_CYCLE
from grasp_env.objects.family_shapes import (
    FLAT_HEIGHT,
    GRASPABLE_WIDTH,
    LARGE_WIDTH,
    MAX_EXTENT,
)
from grasp_env.outcomes import OUTCOMES

# What the 101 were before the diverse objects came: sha256 of the names joined by newlines.
TABLEWARE_LISTS = {
    None: (101, "08d9e4a8e78bbe80e105dae8cf8b9377b6910b2bb25b2dfb8d151bb4be45f0c0"),
    "train": (80, "a123ccda56494420d0eb333a82d59d985eb064c18c3d5b9e9b6a104ad33f181f"),
    "test": (21, "f3829522fc8f824bcbfbfacf4a30a23d2ea8ca0b68fb7c39f1da9293e94adf7b"),
}
RECIPE_HASHES = {
    "bottle": "12a4334c134950be9057de01a78d7f7fc1368389a2d0527926021a16ad4b2db1",
    "bowl": "f423f98da93c7d9cbfe36583c22c5d58f16ad9db6ef061cb30bfd2c6e6169437",
    "cup": "35b2cfd6621e403962b840fc787baf1f178b0ba4f751c64e81c12b625a83e313",
    "plate": "7a1fedf514618da26e6a63d7c89c0937bf1d188cbb6ae67d0ffee345e12702fb",
    "mug": "3a8b0244cd8f594f54c6e63a7818d86c7b34396f034450f4208b66c763ce55c8",
    "sugarbowl": "981f3d2d81d1b240e8587807792462d10fb9101563eaef901b75f930db5820ac",
    "teapot": "24e40bdffaef5ce8a726eed7ffc6d752b232b8b728b96cd671fdd1c08a5e0416",
}
MUG_03_FILES = {
    "collision.obj": "e863fafc3f0bd491d3410eed64554cb117f6d2c9d99783e8e049b505bb2d067f",
    "object.urdf": "475e25127d8c840edc847d32b94bd6719dbbeab5eda1981b83f4a405a2caaba5",
    "visual.obj": "d182f8828ddffebbb1f1b2ca9b6b1da9edcd19d3cd52dabe2130bf4bbeca9f83",
}
# The seeded family test split, pinned (sha256 of the diverse-test family names).
FAMILY_TEST_DIGEST = "a58ebb9c1d205dbe5588549a60cac9fc57f3b10d7bcbdbd65e64b2efd4573176"
# How far the hulls plus pybullet's margin may fall short of the visual surface: 0.73 mm past
# the margin at a cube's corner, 1.24 mm at a triangular prism's 60-degree corner.
MAX_SHORTFALL = COLLISION_MARGIN + 1.25e-3
MIN_TIP_DEG = 5.0  # every object can tip at least this far before it rolls off its base
REFUSE_WIDTH = GripperConfig().max_opening + 0.005  # no open jaw fits around this

SAMPLE = [(f, i) for f in DIVERSE_FAMILIES for i in (0, 3, 4)]  # graspable, large, flat
EVERY_FAMILY_OBJECT = [(f, i) for f in DIVERSE_FAMILIES for i in range(FAMILY_COUNTS[f])]


def _digest(names):
    return hashlib.sha256("\n".join(names).encode()).hexdigest()


# -- the 101 ---------------------------------------------------------------------------------
def test_the_101_are_unchanged():
    for split, (count, digest) in TABLEWARE_LISTS.items():
        names = list_objects(split)
        assert len(names) == count and _digest(names) == digest, split
    assert grasp_env.CATEGORIES == CATEGORIES
    assert CATEGORIES == ("bottle", "bowl", "cup", "plate", "mug", "sugarbowl", "teapot")
    assert {c: recipe_hash(c) for c in CATEGORIES} == RECIPE_HASHES  # recipe sources untouched
    asset = get_object("mug_03")
    meta = json.loads((asset.urdf_path.parent / "meta.json").read_text())
    assert meta["sha256"] == MUG_03_FILES  # the cache entry, byte for byte
    assert asset.split == "train" and split_of("mug_01") == "test"


# -- names, categories, splits ---------------------------------------------------------------
def test_families_names_and_categories():
    assert DIVERSE_FAMILIES == (
        "box",
        "cylinder",
        "ellipsoid",
        "superquadric",
        "prism",
        "lshape",
        "tshape",
        "ushape",
        "ring",
        "blob",
        "blobunion",
    )
    assert sum(FAMILY_COUNTS.values()) == 410
    assert all(30 <= n <= 60 for n in FAMILY_COUNTS.values())
    assert grasp_env.DIVERSE_CATEGORIES == DIVERSE_CATEGORIES == (*DIVERSE_FAMILIES, "kuka")
    assert not set(DIVERSE_CATEGORIES) & set(CATEGORIES)
    assert list_objects(category="box") == [f"box_{i:03d}" for i in range(50)]
    assert len(list_objects(category="kuka")) == 999  # random_urdfs/168 is all NaN
    assert list_objects(category="pybullet-extra") == list(EVAL_ONLY_OBJECTS)
    assert list_objects("train", category="box") == []  # the tableware splits hold no boxes
    names = diverse_names()
    assert len(names) == len(set(names)) == 410 + 999 + 3
    pattern = re.compile("^(" + "|".join((*DIVERSE_FAMILIES, "kuka")) + r")_\d{3}$")
    assert all(pattern.match(n) for n in names if n not in EVAL_ONLY_OBJECTS)
    with pytest.raises(ValueError, match="diverse-train"):
        list_objects("diverse")


def test_splits_are_disjoint_and_cover_every_object():
    splits = {s: list_objects(s) for s in OBJECT_SPLITS}
    assert {s: len(v) for s, v in splits.items()} == {
        "train": 80,
        "test": 21,
        "diverse-train": 325 + 899,
        "diverse-test": 85 + 100,
        "eval-only": 3,
    }
    seen = set()
    for split, names in splits.items():
        assert not seen & set(names), split
        seen |= set(names)
        assert all(split_of(n) == split for n in names)
    assert seen == set(list_objects()) | set(diverse_names())


def test_kuka_split_is_kukas():
    test = list_objects("diverse-test", category="kuka")
    train = list_objects("diverse-train", category="kuka")
    assert test == [f"kuka_{i:03d}" for i in range(0, 1000, 10)]
    assert train == [f"kuka_{i:03d}" for i in range(1000) if i % 10 and i != 168]
    with pytest.raises(ValueError, match="broken"):
        get_object("kuka_168")


def test_family_split_is_seeded_stratified_and_pinned():
    test = list_objects("diverse-test", category=None)
    family_test = [n for n in test if not n.startswith("kuka_")]
    assert _digest(family_test) == FAMILY_TEST_DIGEST
    for family in DIVERSE_FAMILIES:
        members = list_objects(category=family)
        held = [n for n in members if split_of(n) == "diverse-test"]
        assert 0.15 <= len(held) / len(members) <= 0.25, family
        for k, size in enumerate(SIZE_CYCLE):  # each class in both splits
            in_class = [n for n in members if int(n[-3:]) % 5 == k]
            assert 0 < sum(n in held for n in in_class) < len(in_class), (family, size)


def test_eval_only_objects_are_in_no_training_split():
    assert TRAINING_SPLITS == ("train", "diverse-train")
    training = {n for s in TRAINING_SPLITS for n in list_objects(s)}
    assert not training & set(EVAL_ONLY_OBJECTS)
    assert not training & set(list_objects("diverse-test"))
    assert not set(list_objects()) & set(EVAL_ONLY_OBJECTS)  # nor among "all" of the env
    assert all(split_of(n) == "eval-only" for n in EVAL_ONLY_OBJECTS)
    assert set(EVAL_ONLY_OBJECTS) == {"pybullet_duck", "pybullet_teddy", "pybullet_mug"}


def test_names_resolve_and_typos_suggest():
    box = resolve_object("box_007")
    assert (box.category, box.split, box.name) == ("box", split_of("box_007"), "box_007")
    kuka = resolve_object("kuka_001")
    assert (kuka.category, kuka.split) == ("kuka", "diverse-train")
    assert get_object("kuka_010").split == "diverse-test"
    with pytest.raises(UnknownObjectError, match="box_007"):
        get_object("box_7")
    with pytest.raises(UnknownObjectError):
        get_object("box_050")  # one past the family
    with pytest.raises(ValueError, match="built-in"):
        register_object("kuka_001", kuka.urdf_path)


# -- the family geometry ---------------------------------------------------------------------
def _horizontal_width(vertices):
    """Narrowest xy extent over 360 directions, metres."""
    t = np.linspace(0.0, np.pi, 360, endpoint=False)
    extent = vertices[:, :2] @ np.stack([np.cos(t), np.sin(t)])
    return float(np.ptp(extent, axis=0).min())


def _winding_number(mesh, points):
    """(N,) generalised winding numbers: 1 inside a closed mesh, 0 outside (no ray parity)."""
    tri = mesh.triangles[None, :, :, :] - points[:, None, None, :]  # (N, F, 3, 3)
    a, b, c = tri[..., 0, :], tri[..., 1, :], tri[..., 2, :]
    la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
    det = np.einsum("nfi,nfi->nf", a, np.cross(b, c))
    den = (
        la * lb * lc
        + np.einsum("nfi,nfi->nf", a, b) * lc
        + np.einsum("nfi,nfi->nf", b, c) * la
        + np.einsum("nfi,nfi->nf", c, a) * lb
    )
    return np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)


def _shortfall(mesh, hulls, n=2000):
    """Exact largest distance from the visual surface (samples and vertices) to the hulls.

    The surface of a union lies inside none of the eroded cells, so the distance to the
    nearest cell's surface is the distance to the cells.
    """
    samples, _ = trimesh.sample.sample_surface(mesh, n, seed=0)
    points = np.vstack([samples, mesh.vertices])
    best = np.full(len(points), np.inf)
    for hull in hulls:
        with np.errstate(divide="ignore", invalid="ignore"):  # trimesh, on sliver triangles
            _, distance, _ = trimesh.proximity.closest_point(convex.hull_mesh(hull), points)
        best = np.minimum(best, distance)
    return float(best.max())


def check_family_object(family, index):
    g = build_family_geometry(family, index)
    m, p = g.mesh, g.params
    size = SIZE_CYCLE[index % 5]
    assert g.name == f"{family}_{index:03d}" and g.category == family
    assert p["size_class"] == size
    assert m.is_watertight and m.is_volume and m.body_count == 1
    assert abs(m.bounds[0, 2]) < 1e-9  # base on the table
    assert np.allclose(m.bounds[:, :2].mean(axis=0), 0.0, atol=1e-9)  # centred on the z axis
    assert m.extents.max() <= MAX_EXTENT + 1e-9 and np.allclose(p["extents"], m.extents, atol=2e-6)
    if size == "graspable":  # some horizontal width (of a letter's stroke, a ring's tube) fits
        if family == "ring":
            width = 2 * p["tube_radius"] if p["style"] == "torus" else p["outer_radius"]
            width -= 0.0 if p["style"] == "torus" else p["inner_radius"]
        elif family in ("lshape", "tshape", "ushape"):
            width = min(_horizontal_width(h) for h in g.hulls) + 2 * COLLISION_MARGIN
        else:
            width = _horizontal_width(m.vertices)
        assert width <= GRASPABLE_WIDTH + 1e-6 and m.extents[2] >= 0.01
    elif size == "flat":
        assert m.extents[2] <= FLAT_HEIGHT
    elif family == "ring":  # the tube, or the annulus' wall and height, at least LARGE_WIDTH
        if p["style"] == "torus":
            widths = [2 * p["tube_radius"]]
        else:
            widths = [p["outer_radius"] - p["inner_radius"], p["height"]]
        assert min(widths) >= LARGE_WIDTH - 1e-6
    else:  # every convex piece (a box of a letter, one blob) is that wide in every direction
        assert min(convex.min_width(h) for h in g.hulls) + 2 * COLLISION_MARGIN >= LARGE_WIDTH
    assert 0.05 <= g.mass <= 1.0 and 0.5 <= p["friction"] <= 0.8
    json.dumps(p)
    assert 1 <= len(g.hulls) <= 64
    assert all(h.ndim == 2 and h.shape[1] == 3 and h.dtype == np.float64 for h in g.hulls)
    assert max(len(h) for h in g.hulls) <= 600
    # the hulls sit a margin above the table (a blob union may stand on piece corners, a
    # little higher: it then rests up to 0.5 mm lower), and a margin inside the visual surface
    lowest = min(h[:, 2].min() for h in g.hulls)
    assert COLLISION_MARGIN - 1e-9 <= lowest <= COLLISION_MARGIN + 5e-4
    verts = np.vstack(g.hulls)
    assert np.all(_winding_number(m, verts) > 0.5)
    _, distance, _ = trimesh.proximity.closest_point(m, verts)
    assert distance.min() >= COLLISION_MARGIN - 1e-6
    # ... and with the margin they cover the visual surface to within MAX_SHORTFALL
    assert _shortfall(m, g.hulls) <= MAX_SHORTFALL
    # it rests on its base: the centre of mass projects well inside the support polygon
    tip = convex.tipping_angle(m.vertices, m.center_mass)
    assert tip >= np.radians(MIN_TIP_DEG), np.degrees(tip)
    return g


@pytest.mark.parametrize(("family", "index"), SAMPLE)
def test_family_geometry(family, index):
    check_family_object(family, index)


@pytest.mark.slow
@pytest.mark.parametrize(("family", "index"), EVERY_FAMILY_OBJECT)
def test_every_family_object(family, index):
    check_family_object(family, index)


def test_deterministic_same_bytes_and_varied(tmp_path, monkeypatch):
    for family, index in (("blobunion", 1), ("ring", 2), ("superquadric", 5)):
        a, b = build_family_geometry(family, index), build_family_geometry(family, index)
        assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
        assert np.array_equal(a.mesh.faces, b.mesh.faces)
        assert all(np.array_equal(x, y) for x, y in zip(a.hulls, b.hulls, strict=True))
        assert (a.params, a.color, a.mass) == (b.params, b.color, b.mass)
        assert build_family_geometry(family, index + 5).params != a.params
    digests = []
    for cache in ("one", "two"):
        monkeypatch.setenv("VRGRASP_CACHE_DIR", str(tmp_path / cache))
        metas = [build_object(n).urdf_path.parent / "meta.json" for n in ("blob_002", "kuka_003")]
        digests.append([json.loads(m.read_text())["sha256"] for m in metas])
    assert digests[0] == digests[1]


def test_family_urdf_carries_its_friction_and_mass():
    asset = get_object("tshape_001")
    meta = json.loads((asset.urdf_path.parent / "meta.json").read_text())
    urdf = asset.urdf_path.read_text()
    assert f'<lateral_friction value="{meta["params"]["friction"]:g}"/>' in urdf
    assert 'ixy="0"' in urdf and meta["recipe_hash"] and meta["split"] == asset.split
    assert asset.mass == pytest.approx(meta["mass"]) and 0.05 <= asset.mass <= 1.0
    assert load_mesh("tshape_001").is_watertight


# -- pybullet_data's objects -----------------------------------------------------------------
def test_kuka_objects_keep_their_hulls_mass_and_friction():
    g = external_geometry("kuka_001")
    assert g.category == "kuka" and g.params["source"] == "random_urdfs/001/001.urdf"
    assert len(g.hulls) == 5 == g.params["n_hulls"]  # one per `o` group of 001.obj
    assert (g.mass, g.friction, g.params["inertia_scaling"]) == (0.1, 1.0, 3.0)
    assert abs(min(h[:, 2].min() for h in g.hulls)) < 1e-12  # not eroded: base on z = 0
    assert g.mesh.is_volume and np.allclose(g.com, g.mesh.center_mass)
    # the file's inertia (1, 1, 0) is replaced by the hulls' own, times inertia_scaling
    expected = g.mesh.moment_inertia * (0.1 / g.mesh.mass) * 3.0
    assert np.allclose(g.inertia, expected) and np.all(np.diag(g.inertia) < 1e-3)
    asset = get_object("kuka_001")
    urdf = asset.urdf_path.read_text()
    assert '<lateral_friction value="1"/>' in urdf
    assert "pybullet_data" not in urdf  # the entry's own meshes, in the cache
    assert urdf.count('filename="collision.obj"') == 1


# -- in the simulator ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def world():
    from grasp_env.sim import World

    w = World()
    yield w
    w.close()


def _settle(world, asset, place=(0.01, -0.01), rocks=False):
    """Place, settle, check it rests where put, upright (``rocks``: may teeter, not move)."""
    yaw = 0.7
    world.load_object(
        str(asset.urdf_path), (*place, 0.0005), (0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2))
    )
    assert world.settle() or rocks, f"{asset.name} did not come to rest"
    state = world.object_state()
    assert abs(state.position[2]) < 2e-3, f"{asset.name} sank or floats: {state.position[2]}"
    assert np.linalg.norm(np.asarray(state.position[:2]) - place) < 5e-3, asset.name
    up = np.asarray(world.client.getMatrixFromQuaternion(state.quaternion)).reshape(3, 3)[:, 2]
    assert up[2] > 0.999, f"{asset.name} tipped over"
    return state


def _mesh_grasp(world, name, state, max_tries=25, max_screened=None):
    """The first success among the best-ranked collision-free mesh grasps, and the outcomes."""
    from grasp_env.planning import mesh_grasp_candidates

    grasps = mesh_grasp_candidates(
        name, np.asarray(state.position), np.asarray(state.quaternion), np.random.default_rng(0)
    )
    outcomes = []
    screened = grasps.positions[:max_screened], grasps.quaternions[:max_screened]
    for pos, quat in zip(*screened, strict=True):
        if world.pregrasp_collides(pos, quat):
            continue
        result = world.run_trial(pos, quat)
        outcomes.append(result.outcome)
        if result.success or len(outcomes) >= max_tries:
            return result.success, outcomes, len(grasps)
    return False, outcomes, len(grasps)


def _refusable_large(family):
    """The first large object of a family narrower than no open jaw in the horizontal plane."""
    for index in range(3, FAMILY_COUNTS[family], 5):
        if _horizontal_width(build_family_geometry(family, index).mesh.vertices) >= REFUSE_WIDTH:
            return f"{family}_{index:03d}"
    raise AssertionError(f"no {family} wider than {REFUSE_WIDTH} m")


def _check_in_sim(world, family):
    """A graspable one is grasped, a large one is refused, a flat one rests and is tried."""
    graspable = get_object(f"{family}_000")
    ok, outcomes, _ = _mesh_grasp(world, graspable.name, _settle(world, graspable))
    assert ok, f"{graspable.name}: no success in {outcomes}"

    large = get_object(_refusable_large(family))
    state = _settle(world, large)
    mesh = load_mesh(large.name)
    t = np.linspace(0.0, np.pi, 360, endpoint=False)
    narrow = t[np.argmin(np.ptp(mesh.vertices[:, :2] @ np.stack([np.cos(t), np.sin(t)]), axis=0))]
    yaw = 2.0 * np.arctan2(state.quaternion[2], state.quaternion[3])
    closing = np.array([np.cos(narrow + yaw), np.sin(narrow + yaw), 0.0])
    quat = gripper_rotation(closing, np.array([0.0, 0.0, -1.0])).as_quat()[0]
    centre = np.array([state.com[0], state.com[1], large.height - 0.01])
    result = world.run_trial(centre, quat)  # top-down, closing across its narrowest width
    assert not result.success, f"{large.name} was grasped across {REFUSE_WIDTH} m or more"

    flat = get_object(f"{family}_004")
    _, outcomes, _ = _mesh_grasp(world, flat.name, _settle(world, flat), 1, max_screened=300)
    assert set(outcomes) <= set(OUTCOMES)


@pytest.mark.parametrize("family", DIVERSE_FAMILIES)
def test_family_in_the_simulator(world, family):
    _check_in_sim(world, family)


@pytest.mark.parametrize("name", ["kuka_001", "kuka_010", *EVAL_ONLY_OBJECTS])
def test_pybullet_data_objects_rest_where_they_are_put(world, name):
    asset = get_object(name)
    _settle(world, asset)
    assert asset.split in ("diverse-train", "diverse-test", "eval-only")


@pytest.mark.slow
@pytest.mark.parametrize("family", DIVERSE_FAMILIES)
def test_every_family_object_rests(world, family):
    for name in list_objects(category=family):
        _settle(world, get_object(name))


# Teeters by +-0.2 degrees on a sliver of a support triangle next to a vertex 0.2 mm up.
ROCKING = {"kuka_337"}


@pytest.mark.slow
def test_every_kuka_object(world):
    for name in list_objects(category="kuka"):
        _settle(world, get_object(name), rocks=name in ROCKING)


def test_cli_builds_a_split(capsys):
    from vrgrasp.cli import main

    assert main(["assets", "build", "--split", "eval-only"]) == 0
    assert "3 objects ready" in capsys.readouterr().out
    assert main(["assets", "list", "--split", "diverse-test", "--category", "kuka", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == [f"kuka_{i:03d}" for i in range(0, 1000, 10)]
    assert main(["assets", "list", "--category", "families", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)) == 410
