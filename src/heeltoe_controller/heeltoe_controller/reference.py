"""The plan as the controller sees it (thesis ch. 5's reference): the public entry point.

One module per concept, re-exported here so that ``from heeltoe_controller.reference import
ReferenceTrajectory`` keeps working:

* :mod:`heeltoe_controller.reference_trajectory` -- :class:`ReferenceTrajectory`, the plan from
  the planner's three topics (joint trajectory, ZMP reference, trunk pose), with everything the
  controller derives from it by kinematics (sole poses, the foot masses of eq. 2.7, trunk
  derivatives, contact and support, eq. 5.2's foot positions relative to the base) and its
  interpolation at any time;
* :mod:`heeltoe_controller.reference_grid` -- :class:`ReferenceGrid` (the reference on the
  control ticks) and :class:`ReferenceSample` (at one time), value objects;
* :mod:`heeltoe_controller.synthetic_walk` -- :func:`synthetic_walk`, a flat-foot walk
  consistent with the three-mass model for tests and benchmarks without the planner.
"""

from __future__ import annotations

from heeltoe_controller.reference_grid import ReferenceGrid, ReferenceSample
from heeltoe_controller.reference_trajectory import (
    CONTACT_TOLERANCE,
    ReferenceTrajectory,
    ReferenceTrajectoryError,
    rotation_matrices_from_quats,
)
from heeltoe_controller.synthetic_walk import GENERATOR_JERK_WEIGHT, SYNTHETIC_STEP_LENGTH, synthetic_walk

__all__ = [
    "CONTACT_TOLERANCE",
    "GENERATOR_JERK_WEIGHT",
    "SYNTHETIC_STEP_LENGTH",
    "ReferenceGrid",
    "ReferenceSample",
    "ReferenceTrajectory",
    "ReferenceTrajectoryError",
    "rotation_matrices_from_quats",
    "synthetic_walk",
]
