"""The joint command answering an observation (step 5 of the controller tick; thesis 5.2 and 6.4.2).

The command answering observation t_k is the desired state at t_{k+1}: the corrected trunk
``planned trunk[k+1] + (δx, δy, 0)`` and the legs by the analytic IK (6.4.2) of the planned sole
poses relative to it, ``p_sole^base = leg_fk(q_plan)_p - R_trunkᵀ (δx, δy, 0)``, orientation
unchanged, each sole moved by the walk aids (force difference control and touchdown adaptation
shift it along world z, ankle damping turns it, swing foot feedback corrects the swing sole from
the measured base pose).  A target out of reach or beyond the joint limits takes the nearest
feasible pose (the saturating IK; counted in ``ik_saturations``).  The joint velocities are the
plan's plus the finite difference of the IK correction, ``(Δq[k+1] - Δq[k]) / Δt`` with
``Δq = q_ik - q_plan`` (the correction's velocity through the leg's inverse Jacobian, to first
order, without a Jacobian evaluation per tick).
"""

from __future__ import annotations

import numpy as np

from heeltoe_controller.controller_output import ControllerStats, TrunkCommand
from heeltoe_controller.reference import ReferenceGrid
from heeltoe_controller.stabilizer import AnkleDamping, ForceDifferenceControl, SwingFootFeedback, TouchdownAdaptation
from heeltoe_model.robot import RobotParams
from heeltoe_msgs_py.contract import SIDES
from heeltoe_msgs_py.types import JointCommand


class LegCommand:
    """The IK command of the corrected sole targets; holds the last IK correction Δq."""

    def __init__(
        self,
        robot: RobotParams,
        force_difference: ForceDifferenceControl,
        touchdown: TouchdownAdaptation,
        ankle_damping: AnkleDamping,
        swing_feedback: SwingFootFeedback,
    ) -> None:
        from heeltoe_model.inverse_kinematics import make_ik

        self._ik = make_ik("analytic", robot)
        self._ik_saturating = make_ik("analytic", robot, saturate=True)
        self.force_difference = force_difference
        self.touchdown = touchdown
        self.ankle_damping = ankle_damping
        self.swing_feedback = swing_feedback
        self.dq_corr_prev = np.zeros(12)  # Δq of the last command [rad]

    def reset(self) -> None:
        """Forget the last IK correction (a new walk starts from the plan)."""
        self.dq_corr_prev = np.zeros(12)

    def command(
        self,
        g: ReferenceGrid,
        k1: int,
        delta: np.ndarray,
        delta_vel: np.ndarray,
        base_meas: tuple[np.ndarray, np.ndarray] | None,
        dt: float,
        stats: ControllerStats,
    ) -> tuple[JointCommand, TrunkCommand]:
        """The command for plan tick ``k1`` with the trunk correction δ ``delta`` (2,) [m] and its
        velocity ``delta_vel`` (2,) [m/s]; ``base_meas`` the measured (R, p) of base_link while
        walking (swing foot feedback), else None."""
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = g.trunk_R[k1].tolist()
        dx, dy = float(delta[0]), float(delta[1])
        # R_tᵀ (δx, δy, 0)
        sx = r00 * dx + r10 * dy
        sy = r01 * dx + r11 * dy
        sz = r02 * dx + r12 * dy
        q_plan = g.q[k1]
        q = np.empty(12)
        sole_p = g.sole_p_in_base[k1].tolist()
        for i, side in enumerate(SIDES):
            px, py, pz = sole_p[i]
            # world-z shift of this sole, R_tᵀ (0, 0, zs): force difference control and touchdown adaptation
            zs = self.force_difference.sole_z_shift(i) + self.touchdown.sole_z_shift(i, k1)
            target: tuple[float, float, float] | np.ndarray = (
                px - sx + zs * r20, py - sy + zs * r21, pz - sz + zs * r22
            )
            target, R = self.ankle_damping.turn_sole(i, k1, target, g.sole_R_in_base[k1, i])
            if base_meas is not None:
                target, R = self.swing_feedback.sole_target(i, k1, target, R, base_meas)
            try:
                q[6 * i : 6 * i + 6] = self._ik.solve(side, R, target)
            except Exception:  # IKError: out of reach / limits -> the nearest feasible pose
                stats.ik_saturations += 1
                q[6 * i : 6 * i + 6] = self._ik_saturating.solve(side, R, target)
        dq_corr = q - q_plan
        dq = g.dq[k1] + (dq_corr - self.dq_corr_prev) / dt
        self.dq_corr_prev = dq_corr
        pos = g.trunk_pos[k1].copy()
        pos[0] += dx
        pos[1] += dy
        vel = g.trunk_vel[k1].copy()
        vel[0] += float(delta_vel[0])
        vel[1] += float(delta_vel[1])
        return JointCommand(position=q, velocity=dq), TrunkCommand(pos, vel, np.array([dx, dy]))
