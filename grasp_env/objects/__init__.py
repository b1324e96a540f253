"""The objects: 101 tableware recipes, diverse families, pybullet_data's objects, the cache.

The tableware keeps its novel-object split; the diverse families (boxes to blob unions),
Kuka's random_urdfs and the evaluation-only pybullet_data objects have their own
(`grasp_env.objects.diverse`).

This subpackage never imports pybullet; it writes URDF/OBJ files that
``grasp_env.sim`` loads.
"""

from grasp_env.objects.catalog import (
    COLLISION_WARN_MM,
    MAX_NAME_LENGTH,
    CollisionMismatchWarning,
    ObjectAsset,
    UnknownObjectError,
    build_all,
    build_object,
    cache_dir,
    get_object,
    list_objects,
    load_mesh,
    register_object,
    resolve_object,
)
from grasp_env.objects.diverse import (
    ALL_CATEGORIES,
    DIVERSE_CATEGORIES,
    EVAL_ONLY_OBJECTS,
    OBJECT_SPLITS,
    TRAINING_SPLITS,
    category_index,
)
from grasp_env.objects.families import DIVERSE_FAMILIES, FAMILY_COUNTS, build_family_geometry
from grasp_env.objects.recipes import (
    CATEGORIES,
    COLLISION_MARGIN,
    OBJECT_COUNTS,
    ObjectGeometry,
    build_geometry,
    recipe_hash,
)
from grasp_env.objects.split import (
    DIVERSE_VALIDATION_OBJECTS,
    TEST_OBJECTS,
    VALIDATION_OBJECTS,
    split_of,
)

__all__ = [
    "ALL_CATEGORIES",
    "CATEGORIES",
    "COLLISION_MARGIN",
    "COLLISION_WARN_MM",
    "DIVERSE_CATEGORIES",
    "DIVERSE_FAMILIES",
    "DIVERSE_VALIDATION_OBJECTS",
    "EVAL_ONLY_OBJECTS",
    "FAMILY_COUNTS",
    "MAX_NAME_LENGTH",
    "OBJECT_COUNTS",
    "OBJECT_SPLITS",
    "TEST_OBJECTS",
    "TRAINING_SPLITS",
    "VALIDATION_OBJECTS",
    "CollisionMismatchWarning",
    "ObjectAsset",
    "ObjectGeometry",
    "UnknownObjectError",
    "build_all",
    "build_family_geometry",
    "build_geometry",
    "build_object",
    "cache_dir",
    "category_index",
    "get_object",
    "list_objects",
    "load_mesh",
    "recipe_hash",
    "register_object",
    "resolve_object",
    "split_of",
]
