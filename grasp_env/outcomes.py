"""Outcomes room: the names a grasp trial can end with (pure Python, no simulator).

The simulator (`grasp_env.sim`, running `grasp_env.trial`'s protocol) labels every trial
with one of them, the dataset stores their index (``/grasps/outcome``), the env reports one
as ``info["outcome"]`` and the agents' tables count them, all in this order.
"""

from __future__ import annotations

__all__ = ["OUTCOMES"]

OUTCOMES: tuple[str, ...] = ("success", "collision", "empty", "dropped")
"""A trial's outcomes, in the order datasets index them and tables show them: ``success``
(held through the lift and shake), ``collision`` (no opening of the open gripper fits at the
pre-grasp pose), ``empty`` (the fingers closed without a hold on the object), ``dropped``
(closed on it, but it was lost or not lifted high enough)."""
