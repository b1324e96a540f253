import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from grasp_env.objects import (
    CATEGORIES,
    COLLISION_MARGIN,
    OBJECT_COUNTS,
    TEST_OBJECTS,
    VALIDATION_OBJECTS,
    build_geometry,
    recipe_hash,
    split_of,
)
from grasp_env.objects.recipes import builtin_names

# (height range, largest xy extent range) in metres, handles and spouts included.
SIZES = {
    "bottle": ((0.15, 0.30), (0.05, 0.09)),
    "bowl": ((0.05, 0.09), (0.11, 0.20)),
    "cup": ((0.07, 0.12), (0.06, 0.095)),
    "plate": ((0.015, 0.03), (0.15, 0.27)),
    "mug": ((0.08, 0.11), (0.085, 0.13)),
    "sugarbowl": ((0.07, 0.12), (0.11, 0.16)),
    "teapot": ((0.11, 0.20), (0.18, 0.28)),
}
BODY_DIAMETER = {"mug": (0.07, 0.09), "sugarbowl": (0.09, 0.12), "teapot": (0.12, 0.18)}
VESSELS = ("bowl", "cup", "plate", "mug", "sugarbowl", "teapot")
ONE_PER_CATEGORY = [(c, 1) for c in CATEGORIES]
EVERY_OBJECT = [(c, i) for c in CATEGORIES for i in range(OBJECT_COUNTS[c])]


def test_counts_and_names():
    assert CATEGORIES == ("bottle", "bowl", "cup", "plate", "mug", "sugarbowl", "teapot")
    assert [OBJECT_COUNTS[c] for c in CATEGORIES] == [15, 15, 15, 14, 14, 14, 14]
    names = builtin_names()
    assert len(names) == 101 == len(set(names))
    assert names[0] == "bottle_00" and names[-1] == "teapot_13"


def test_split_has_three_novel_objects_per_category():
    assert len(TEST_OBJECTS) == 21
    for c in CATEGORIES:
        assert sum(n.startswith(c + "_") for n in TEST_OBJECTS) == 3
    assert all(split_of(n) == "test" for n in TEST_OBJECTS)
    assert sum(split_of(n) == "train" for n in builtin_names()) == 80
    with pytest.raises(ValueError, match="mug_03"):
        split_of("mug_99")


def test_validation_objects_are_the_first_training_object_of_each_category():
    names = builtin_names()
    first_train = tuple(
        next(n for n in names if n.startswith(c + "_") and split_of(n) == "train")
        for c in CATEGORIES
    )
    assert VALIDATION_OBJECTS == first_train
    assert VALIDATION_OBJECTS == (
        "bottle_00",
        "bowl_00",
        "cup_01",
        "plate_01",
        "mug_00",
        "sugarbowl_00",
        "teapot_00",
    )
    assert not set(VALIDATION_OBJECTS) & TEST_OBJECTS


def test_bad_category_and_index():
    with pytest.raises(ValueError, match="bottle"):
        build_geometry("vase", 0)
    with pytest.raises(ValueError, match=r"\[0, 14\)"):
        build_geometry("mug", 14)


def _hull_distance(points, hulls):
    """Lower bound of the distance from each point to the union of hulls (<= 0 inside)."""
    best = np.full(len(points), np.inf)
    for h in hulls:
        eq = ConvexHull(h).equations
        best = np.minimum(best, (points @ eq[:, :3].T + eq[:, 3]).max(axis=1))
    return best


def _ray_wall_thickness(mesh, zs):
    """Thickness along +y rays from the axis (handles and spouts lie in the x-z plane)."""
    out = []
    for z in zs:
        locs, _, _ = mesh.ray.intersects_location([[0, 0, z]], [[0, 1, 0]])
        ys = np.sort(locs[:, 1]) if len(locs) else np.array([])
        if len(ys) >= 2:
            out.append(ys[1] - ys[0])
    return np.array(out)


def check_object(category, index):
    g = build_geometry(category, index)
    m = g.mesh
    assert g.name == f"{category}_{index:02d}" and g.category == category
    assert m.is_watertight and m.is_volume
    assert len(m.faces) < 7000
    assert abs(m.bounds[0, 2]) < 1e-6
    assert np.allclose(m.bounds[:, :2].mean(axis=0) * [0, 1], 0, atol=1e-3)  # centred in y
    (h_lo, h_hi), (w_lo, w_hi) = SIZES[category]
    assert h_lo <= m.extents[2] <= h_hi, m.extents
    assert w_lo <= m.extents[:2].max() <= w_hi, m.extents
    if category in BODY_DIAMETER:
        lo, hi = BODY_DIAMETER[category]
        assert lo <= m.extents[1] <= hi + 0.012, m.extents  # y: across handles, lid overhang
    assert 0.05 <= g.mass <= 1.0
    if category == "bottle":
        assert 0.2 <= g.mass <= 0.7
    assert len(g.hulls) <= 300 if category == "teapot" else len(g.hulls) <= 200
    if category not in ("sugarbowl", "teapot"):
        assert len(g.hulls) <= 150
    assert all(h.ndim == 2 and h.shape[1] == 3 and h.dtype == np.float64 for h in g.hulls)
    # the table contact is one cell: only one hull reaches down to the margin
    assert sum(h[:, 2].min() < COLLISION_MARGIN + 1e-4 for h in g.hulls) == 1
    if category in VESSELS:
        assert min(v for k, v in g.params.items() if k in ("wall", "floor", "lid_wall")) >= 3e-3
        zs = np.linspace(0.3, 0.8, 5) * m.extents[2] if category != "plate" else []
        thickness = _ray_wall_thickness(m, zs)
        assert len(thickness) == 0 or thickness.min() >= 3e-3 - 1e-4, thickness
    # every hull vertex inside the mesh (or within 1 mm of it)
    verts = np.vstack(g.hulls)
    outside = verts[~m.contains(verts)]
    if len(outside):
        assert -trimesh.proximity.signed_distance(m, outside).min() <= 1e-3
    # the hulls, inflated by the margin, cover the visual surface to within 1 mm
    samples, _ = trimesh.sample.sample_surface(m, 2000, seed=0)
    gap = _hull_distance(samples, g.hulls)
    assert gap.max() <= COLLISION_MARGIN + 1.0e-3, gap.max()
    return g


@pytest.mark.parametrize(("category", "index"), ONE_PER_CATEGORY)
def test_object_geometry(category, index):
    check_object(category, index)


@pytest.mark.slow
@pytest.mark.parametrize(("category", "index"), EVERY_OBJECT)
def test_every_object_geometry(category, index):
    check_object(category, index)


def test_deterministic_and_varied():
    a, b = build_geometry("mug", 3), build_geometry("mug", 3)
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    assert np.array_equal(a.mesh.faces, b.mesh.faces)
    assert len(a.hulls) == len(b.hulls)
    assert all(np.array_equal(x, y) for x, y in zip(a.hulls, b.hulls, strict=True))
    assert a.params == b.params and a.color == b.color and a.mass == b.mass
    c = build_geometry("mug", 4)
    assert c.params != a.params and c.color != a.color
    assert recipe_hash("mug") == recipe_hash("mug") != recipe_hash("cup")
    assert len(recipe_hash("mug")) == 64


def test_variety_within_category():
    radii = {build_geometry("bowl", i).params["diameter"] for i in range(5)}
    assert len(radii) == 5 and max(radii) - min(radii) > 0.02
    styles = {build_geometry("mug", i).params["style"] for i in range(14)}
    assert len(styles) >= 3
