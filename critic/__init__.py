"""The geometry-aware grasp critic (PyTorch): shape network, projection layer, outcome networks.

    import critic
    c = critic.load()                           # the recommended critic, critic.RECOMMENDED
    c = critic.load("geometry-aware")           # a shipped name (critic.SHIPPED) or a path
    critic.SHIPPED["geometry-aware"]            # its card: recipe, gripper, camera, metrics
    p = c.score(obs, poses)                     # (N, 7) world poses -> (N,) probabilities
    occupancy, lower = c.predict_shape(obs)     # (32, 32, 32) in the world-aligned grid
    c.check_env(env)                            # warns if env's gripper or camera differ
    obs = critic.observation_from_rgbd(rgb, depth, K, cam_to_world)   # a real camera's frame

One default: wherever no critic is named, ``critic.RECOMMENDED`` (the generalist) is used, as
the critic that plans best; `critic.shipped` says which shipped critic to use when, and why a
few recorded figures name the paper's ``"geometry-aware"`` critic instead.

This package imports torch and never pybullet; it reads data through `grasp_env.dataset` and
cameras through `grasp_env.camera`. ``critic.RECOMMENDED`` and ``critic.SHIPPED`` (names and
cards) and ``critic.observation_from_rgbd`` (numpy) are available without importing torch.
"""

from grasp_env import __version__

__all__ = [
    "RECOMMENDED",
    "SHIPPED",
    "CriticMismatchWarning",
    "GraspCritic",
    "load",
    "observation_from_rgbd",
    "__version__",
]


def __getattr__(name: str):
    if name in ("RECOMMENDED", "SHIPPED"):  # names and cards only: no torch
        from critic import shipped

        return getattr(shipped, name)
    if name in ("CriticMismatchWarning", "GraspCritic", "load"):
        from critic import api

        return getattr(api, name)
    if name == "observation_from_rgbd":  # numpy only: it lives with the camera in grasp_env
        from grasp_env.rgbd import observation_from_rgbd

        return observation_from_rgbd
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
