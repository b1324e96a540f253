"""The objects the critic holds out for validation: training objects only, by a fixed rule."""

from grasp_env.objects import (
    DIVERSE_CATEGORIES,
    DIVERSE_VALIDATION_OBJECTS,
    VALIDATION_OBJECTS,
    list_objects,
    split_of,
)
from grasp_env.objects.diverse import diverse_names


def test_diverse_validation_objects_are_every_20th_diverse_train_object_of_each_category():
    rule = [n for c in DIVERSE_CATEGORIES for n in diverse_names("diverse-train", c)[::20]]
    assert list(DIVERSE_VALIDATION_OBJECTS) == rule
    assert len(DIVERSE_VALIDATION_OBJECTS) == 67
    assert {split_of(n) for n in DIVERSE_VALIDATION_OBJECTS} == {"diverse-train"}
    kuka = [int(n[5:]) for n in DIVERSE_VALIDATION_OBJECTS if n.startswith("kuka_")]
    assert len(kuka) == 45 and not any(k % 10 == 0 for k in kuka)  # Kuka's test numbers end in 0
    assert {n.rpartition("_")[0] for n in DIVERSE_VALIDATION_OBJECTS} == set(DIVERSE_CATEGORIES)


def test_tableware_validation_objects_are_training_objects():
    assert set(VALIDATION_OBJECTS) <= set(list_objects("train"))
    assert not set(VALIDATION_OBJECTS) & set(DIVERSE_VALIDATION_OBJECTS)
