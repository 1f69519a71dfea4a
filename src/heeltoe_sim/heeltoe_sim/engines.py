"""The backend factory: one seam for the physics engines (``physics_engine`` of the sim node).

Both engines speak the backend interface of :mod:`heeltoe_sim.backend` (``reset() /
step(command) -> Observation / push / close`` and the ground-truth helpers) and read the same
generated URDF of :mod:`heeltoe_model.robot`.  No rclpy here.
"""

from __future__ import annotations

from typing import Any

from heeltoe_model.robot import RobotParams
from heeltoe_sim.backend import PyBulletBackend
from heeltoe_sim.backend_base import CONTACT_DAMPING, CONTACT_STIFFNESS, SimError

ENGINES = ("pybullet", "mujoco")


def check_engine(engine: str) -> str:
    if engine not in ENGINES:
        raise SimError(f"physics_engine = {engine!r} must be one of {', '.join(ENGINES)}")
    return engine


def make_backend(
    engine: str,
    robot: RobotParams,
    *,
    contact_stiffness: float | None = None,
    contact_damping: float | None = None,
    **kwargs: Any,
) -> Any:
    """A backend of ``engine`` for ``robot`` (the keyword arguments of :class:`PyBulletBackend`).

    ``contact_stiffness`` / ``contact_damping`` None = the engine's defaults."""
    check_engine(engine)
    k = CONTACT_STIFFNESS if contact_stiffness is None else float(contact_stiffness)
    d = CONTACT_DAMPING if contact_damping is None else float(contact_damping)
    if engine == "mujoco":
        from heeltoe_sim.mujoco_backend import MuJoCoBackend

        return MuJoCoBackend(robot, contact_stiffness=k, contact_damping=d, **kwargs)
    return PyBulletBackend(robot, contact_stiffness=k, contact_damping=d, **kwargs)
