"""The 101 procedural objects: recipes, the novel-object split, the asset cache.

This subpackage never imports pybullet; it writes URDF/OBJ files that
``grasp_env.sim`` loads.
"""

from grasp_env.objects.catalog import (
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
from grasp_env.objects.recipes import (
    CATEGORIES,
    COLLISION_MARGIN,
    OBJECT_COUNTS,
    ObjectGeometry,
    build_geometry,
    recipe_hash,
)
from grasp_env.objects.split import TEST_OBJECTS, VALIDATION_OBJECTS, split_of

__all__ = [
    "CATEGORIES",
    "COLLISION_MARGIN",
    "OBJECT_COUNTS",
    "TEST_OBJECTS",
    "VALIDATION_OBJECTS",
    "ObjectAsset",
    "ObjectGeometry",
    "UnknownObjectError",
    "build_all",
    "build_geometry",
    "build_object",
    "cache_dir",
    "get_object",
    "list_objects",
    "load_mesh",
    "recipe_hash",
    "register_object",
    "resolve_object",
    "split_of",
]
