"""The plan as the controller's tick reads it: value objects, no behaviour.

:class:`ReferenceGrid` -- the reference sampled at the control ticks ``t_k = k Δt`` (trunk,
joints, soles in odom and in base_link, foot masses, the three-mass ZMP of eq. 2.3-2.4, contact
and support per tick); :class:`ReferenceSample` -- the reference at one time.  Both are made by
:class:`heeltoe_controller.reference_trajectory.ReferenceTrajectory`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ReferenceGrid:
    """The reference sampled at t_k = k Δt, k = 0 .. K-1 (plan time; past the end: the last
    sample).  Per-foot arrays have axis 1 = (left, right) in :data:`SIDES` order."""

    dt: float  # Δt [s]
    t: np.ndarray  # (K,) [s]
    q: np.ndarray  # (K, 12) [rad]
    dq: np.ndarray  # (K, 12) [rad/s]
    zmp: np.ndarray  # (K, 2) reference ZMP in odom [m]
    trunk_pos: np.ndarray  # (K, 3) [m]
    trunk_vel: np.ndarray  # (K, 3) [m/s]
    trunk_acc: np.ndarray  # (K, 3) [m/s²]
    trunk_quat: np.ndarray  # (K, 4) xyzw
    trunk_R: np.ndarray  # (K, 3, 3)
    sole_R: np.ndarray  # (K, 2, 3, 3) sole orientation in odom
    sole_p: np.ndarray  # (K, 2, 3) sole position in odom [m]
    sole_R_in_base: np.ndarray  # (K, 2, 3, 3) = leg_fk(q) rotation (IK target)
    sole_p_in_base: np.ndarray  # (K, 2, 3) = leg_fk(q) position [m] (IK target)
    foot_p: np.ndarray  # (K, 2, 3) foot masses (ankle points) in odom [m]
    foot_acc: np.ndarray  # (K, 2, 3) [m/s²]
    zmp_model: np.ndarray  # (K, 2) three-mass ZMP (eq. 2.3-2.4) of the reference motion [m]
    contact: np.ndarray  # (K, 2) bool
    support: np.ndarray  # (K,) int: index into SIDES of the support foot
    n_plan: int  # ticks 0 .. n_plan-1 lie within the plan [t_0, t_end]

    @property
    def size(self) -> int:
        return int(self.t.size)


@dataclass(frozen=True)
class ReferenceSample:
    """The reference at one time (see :meth:`ReferenceTrajectory.at`)."""

    t: float
    q: np.ndarray
    dq: np.ndarray
    zmp: np.ndarray
    trunk_pos: np.ndarray
    trunk_vel: np.ndarray
    trunk_acc: np.ndarray
    trunk_quat: np.ndarray
    sole_R: np.ndarray  # (2, 3, 3)
    sole_p: np.ndarray  # (2, 3)
    contact: np.ndarray  # (2,) bool
    support: int
