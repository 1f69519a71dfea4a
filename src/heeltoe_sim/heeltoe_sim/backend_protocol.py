"""The backend seam (issue #12): what an in-process closed loop needs of a world.

:class:`heeltoe_sim.backend.PyBulletBackend`, :class:`heeltoe_sim.mujoco_backend.MuJoCoBackend`
and the ideal three-mass world (:class:`heeltoe_controller.ideal_model.IdealThreeMassWorld`)
satisfy it structurally (no inheritance), so :func:`heeltoe_walk.episode.run_episode` runs the
controller core against any of them with the same code.  No physics engine and no rclpy here.

* ``reset() -> Observation``: the world at rest, ``t = 0``;
* ``step(command) -> Observation``: hold ``command`` for one control period, observe at ``t + T``;
* ``push(force_xyz)``: push ``base_link`` with ``force_xyz`` [N] (world axes) from the next step on
  (a world that cannot be pushed raises, naming the force);
* ``close()``: release the world (the loop calls it once, also after an error).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from heeltoe_msgs_py.types import JointCommand, Observation


@runtime_checkable
class Backend(Protocol):
    """A world the controller core ticks against (see the module docstring)."""

    def reset(self) -> Observation: ...

    def step(self, command: JointCommand) -> Observation: ...

    def push(self, force_xyz: Sequence[float] | np.ndarray) -> None: ...

    def close(self) -> None: ...
