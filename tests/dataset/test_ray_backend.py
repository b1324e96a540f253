import pytest

ray = pytest.importorskip("ray")

from grasp_env.dataset.runner import generate_dataset  # noqa: E402
from grasp_env.dataset.storage import read_manifest  # noqa: E402


def test_ray_backend_equals_local(tiny_preset_path, reference_dataset, tmp_path, shard_bytes):
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        result = generate_dataset(
            tiny_preset_path, tmp_path / "ray", workers=2, backend="ray", progress=False
        )
    finally:
        ray.shutdown()
    assert result["complete"]
    assert result["digest"] == read_manifest(reference_dataset)["digest"]
    assert shard_bytes(tmp_path / "ray") == shard_bytes(reference_dataset)
