"""The leg IK interface shared by the three solvers of thesis 6.4.

:class:`LegIK` maps a pose ``(R, p)`` of the ``<side>sole`` frame in ``base_link`` to the six
joints of that leg and raises :class:`IKError` (naming the target and why) when it is
unreachable; its reach check is the triangle inequality of the hip-ankle distance,
``|l_t - l_s| < ‖hip - ankle‖ <= l_t + l_s`` (6.4.2).  The helpers check targets and mirror
a right-leg pose into a left-leg one through base_link's xz plane (``M = diag(1, -1, 1)``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np

from heeltoe_model.joints import SIDES
from heeltoe_model.leg_geometry import LegGeometry
from heeltoe_model.robot import RobotParams

IK_METHODS = ("analytic", "numerical", "sampling")
_CACHE_VERSION = "sampling-ik-v2"
_REACH_EPS = 1e-10  # [m] a target this far beyond full extension still counts as reachable
_LIMIT_EPS = 1e-9  # [rad] joint-limit tolerance for rounding


class IKError(ValueError):
    """A leg pose has no inverse-kinematics solution; the message names the target and why."""


def _check_side(side: str) -> None:
    if side not in SIDES:
        raise IKError(f"side {side!r} must be one of {SIDES}")


def _fmt_target(side: str, p: Sequence[float] | np.ndarray) -> str:
    return f"{side}sole target p = ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m"


def _as_target(side: str, R: Any, p: Any) -> tuple[np.ndarray, np.ndarray]:
    """One target (R (3, 3), p (3,)) of ``side``'s sole as float arrays; IKError naming the side
    or the shapes otherwise."""
    _check_side(side)
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    if R.shape != (3, 3) or p.shape != (3,):
        raise IKError(f"target must be R (3, 3) and p (3,); got {R.shape} and {p.shape}")
    return R, p


def _as_targets(side: str, R: Any, p: Any) -> tuple[np.ndarray, np.ndarray]:
    """N targets (R (N, 3, 3), p (N, 3)) of ``side``'s sole as float arrays; IKError naming the
    side, the shapes or non-finite values otherwise."""
    _check_side(side)
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    if R.ndim != 3 or R.shape[1:] != (3, 3) or p.shape != (R.shape[0], 3):
        raise IKError(f"targets must be R (N, 3, 3) and p (N, 3); got {R.shape} and {p.shape}")
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(p))):
        raise IKError("targets contain non-finite values")
    return R, p


def _mirror_pose(R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reflection through base_link's xz plane, ``M = diag(1, -1, 1)``: (M R M, M p).

    A left-leg pose reflected is a right-leg pose with the mirrored joints
    (:func:`_mirror_joints`): ``M Rz(a) M = Rz(-a)``, ``M Rx(a) M = Rx(-a)``, ``M Ry(a) M = Ry(a)``.
    """
    s = np.array([1.0, -1.0, 1.0])
    return R * s[..., :, None] * s[..., None, :], p * s


_MIRROR_JOINTS = np.array([-1.0, -1.0, 1.0, 1.0, 1.0, -1.0])


def _mirror_joints(q: np.ndarray) -> np.ndarray:
    """Left-leg joints of the mirrored pose: yaw, roll and ankle roll change sign."""
    return q * _MIRROR_JOINTS


class LegIK(ABC):
    """A leg IK solver.  ``position_tolerance`` [m] / ``orientation_tolerance`` [rad]: the
    guaranteed accuracy of FK(IK(x)) for reachable targets.

    ``R`` must be a proper rotation matrix (not checked on the hot path); ``side`` is
    ``"l_"`` or ``"r_"``.  Solvers hold scratch state (Pinocchio data): one instance per thread.
    """

    method: str = ""
    position_tolerance: float = 0.0
    orientation_tolerance: float = 0.0

    def __init__(self, robot: RobotParams) -> None:
        self.robot = robot
        self.geometry = LegGeometry.from_robot(robot)
        lo, hi = robot.joint_position_bounds()
        self.lower = {"l_": lo[:6].copy(), "r_": lo[6:].copy()}
        self.upper = {"l_": hi[:6].copy(), "r_": hi[6:].copy()}

    @abstractmethod
    def solve(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        """Joints (6,) [rad] placing ``<side>sole`` at (R, p) in base_link; IKError if unreachable."""

    @abstractmethod
    def solve_many(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        """Vectorised :meth:`solve` for R (N, 3, 3), p (N, 3) -> (N, 6)."""

    def _reach_check(self, side: str, R: np.ndarray, p: np.ndarray) -> None:
        """IKError if the hip-ankle distance exceeds l_t + l_s (or is below |l_t - l_s|)."""
        g = self.geometry
        ankle = p + g.ankle_height * R[:, 2]
        d = float(np.linalg.norm(g.hip_point(side) - ankle))
        lt, ls = g.thigh_length, g.shank_length
        if d > lt + ls + _REACH_EPS:
            raise IKError(
                f"{_fmt_target(side, p)} is out of reach by {d - lt - ls:.6f} m "
                f"(hip-ankle distance {d:.6f} m > l_t + l_s = {lt + ls:.6f} m)"
            )
        if d < abs(lt - ls) + 1e-9:
            raise IKError(
                f"{_fmt_target(side, p)} is too close to the hip: hip-ankle distance {d:.6f} m "
                f"<= |l_t - l_s| = {abs(lt - ls):.6f} m"
            )
