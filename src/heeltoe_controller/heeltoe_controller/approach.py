"""The IDLE approach: a minimum-jerk move from the measured pose to the plan's first sample.

Over T = ``approach_time`` [s] from t_0 (the first IDLE tick with this target),

    q(t) = q_0 + (q_1 - q_0) s(τ),   s = 10τ³ - 15τ⁴ + 6τ⁵,   τ = (t + Δt - t_0) / T,
    dq(t) = (q_1 - q_0) 30 τ² (1 - τ)² / T,

evaluated at the end of the tick (t + Δt), like every command; q_1 is held from τ >= 1.  q_0 is
what the robot was last commanded (a new plan while IDLE) or, after a reset, its measured pose,
so nothing jumps: a step to the plan's first pose made the stance feet slide ~3 cm in PyBullet,
which shifted the whole walk against its reference.  A new target q_1 starts a new segment.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from heeltoe_msgs_py.types import JointCommand

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ApproachSegment:
    t0: float  # t_0 [s]
    q0: np.ndarray  # (12,) q_0 [rad]
    q1: np.ndarray  # (12,) the target q_1 [rad]


class MinimumJerkApproach:
    """State: the current :class:`ApproachSegment` (None: none begun since :meth:`clear`)."""

    def __init__(self) -> None:
        self.segment: ApproachSegment | None = None

    def clear(self) -> None:
        """Forget the segment: the next :meth:`command` starts from its ``q_from`` again."""
        self.segment = None

    def remaining(self, t: float, target: np.ndarray, duration: float) -> float:
        """Time [s] until the move to ``target`` is complete (``duration`` if it has not begun)."""
        seg = self.segment
        if seg is None or not np.array_equal(seg.q1, target):
            return duration
        return max(0.0, seg.t0 + duration - t)

    def command(self, t: float, dt: float, target: np.ndarray, duration: float, q_from: np.ndarray) -> JointCommand:
        """The command of the tick at ``t`` (period ``dt``) towards ``target`` over ``duration``;
        ``q_from`` is q_0 if this tick begins a segment."""
        seg = self.segment
        if seg is None or not np.array_equal(seg.q1, target):
            seg = ApproachSegment(float(t), np.array(q_from, dtype=float), target.copy())
            self.segment = seg
            _log.info("approaching the plan's first pose from t = %.3f s (%.2f s, max joint change %.3f rad)",
                      t, duration, float(np.max(np.abs(target - seg.q0))))
        q0, q1 = seg.q0, seg.q1
        tau = 1.0 if duration <= 0.0 else (t + dt - seg.t0) / duration
        if tau >= 1.0:
            return JointCommand(position=q1.copy(), velocity=np.zeros(12))
        tau = max(tau, 0.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = 30.0 * tau * tau * (1.0 - tau) ** 2 / duration
        return JointCommand(position=q0 + (q1 - q0) * s, velocity=(q1 - q0) * ds)
