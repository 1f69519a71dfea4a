"""The whole-body correction of the planned trunk (beyond the thesis; :func:`whole_body_correction`)
and the trunk :func:`heeltoe_planner.plan.make_plan` publishes (:func:`plan_trunk`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from heeltoe_model.robot import RobotParams
from heeltoe_planner.plan_joints import _ik_all
from heeltoe_planner.swing import FootTrajectory

WHOLE_BODY_SENSITIVITY = 0.8  # c: whole-body ZMP shift per trunk shift with the feet fixed [-]
UPRIGHT = np.array([0.0, 0.0, 0.0, 1.0])  # trunk orientation (x, y, z, w)


def whole_body_correction(
    t: np.ndarray,
    base_pos: np.ndarray,
    feet: Mapping[str, FootTrajectory],
    zmp_target: np.ndarray,
    kin: Any,
    ik_solver: Any,
    iterations: int,
    sensitivity: float = WHOLE_BODY_SENSITIVITY,
    saturated: list[bool] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[float]]:
    """Correct the trunk so the **multi-body** ZMP of the joint motion tracks the reference.

    Beyond the thesis: the three-mass model lumps each whole leg (16 kg) at its foot, so the
    real robot's ZMP (Pinocchio, on the URDF's mass distribution) misses the reference by
    ~8 cm RMS at table 7.1, most of it in the short double support.  Like the second stage of
    Kajita et al.'s 2003 preview pattern generator, each pass measures the error
    ``e = p_wb(base, q) - p_ref``, shifts the trunk by ``δ`` solving the cart-table equation

        c (δ - (z_c / g) δ̈) = -e        δ(t_0) = -e(t_0) / c,  δ(t_N) = -e(t_N) / c

    (``z_c`` the whole-body COM height, ``c`` the ZMP shift per trunk shift with the feet held),
    with the same banded BVP solver as eq. (4.4)-(4.7), and re-runs the IK.  The end values are
    the static solution: at rest the crouched legs put the real COM ~31 mm ahead of the ankles,
    so the balanced stand pose has the trunk ~4 cm behind the feet's midpoint (the controller
    moves the robot there while it is idle).  The fixed point is the plan whose whole-body ZMP
    equals the reference; it converges geometrically (about x2.5 per pass at table 7.1).

    Returns (base_pos (N,3), q (N,12), final whole-body ZMP (N,2), RMS error per pass [m]);
    ``saturated`` (if given) gets, per IK pass, whether ``ik_solver`` saturated a sample
    (:meth:`~heeltoe_model.ik_analytic.AnalyticLegIK.solve_many_flagged`; False for a solver
    without it).
    """
    from heeltoe_model.kinematics import whole_body_zmp_evaluator
    from heeltoe_planner.three_mass import solve_trunk

    pos = np.array(base_pos, dtype=float)
    quat = np.tile(UPRIGHT, (t.size, 1))
    rotations: dict[str, np.ndarray] = {}
    q = _ik_all(ik_solver, feet, pos, rotations, saturated)
    z_c = float(kin.com(pos[0], quat[0], q[0])[2])
    history: list[float] = []
    wb_of = whole_body_zmp_evaluator(kin, t, quat)
    wb = wb_of(pos, q)
    for _ in range(max(0, int(iterations))):
        e = wb - zmp_target
        history.append(float(np.sqrt(np.mean(np.sum(e * e, axis=1)))))
        rhs = -e / sensitivity
        delta = solve_trunk(t, rhs, (), 1.0, z_c, tuple(rhs[0]), tuple(rhs[-1])).pos[:, :2]
        pos[:, :2] += delta
        q = _ik_all(ik_solver, feet, pos, rotations, saturated)
        wb = wb_of(pos, q)
    e = wb - zmp_target
    history.append(float(np.sqrt(np.mean(np.sum(e * e, axis=1)))))
    return pos, q, wb, history


def plan_trunk(
    motion: Any, kin: Any, robot: RobotParams, iterations: int, final_ik: Any = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, list[float], np.ndarray | None]:
    """The trunk :func:`make_plan` publishes: the three-mass trunk of eq. (4.3)-(4.7)
    (``iterations`` = 0) or its :func:`whole_body_correction` with discrete velocities and
    accelerations (``motion`` a :class:`heeltoe_planner.plan.Motion`); returns (pos, vel, acc
    (N, 3), the corrected whole-body ZMP or None, the correction's RMS error per pass, the joint
    angles of its last pass if no sample of it saturated and ``final_ik`` (the plan's leg IK)
    is an AnalyticLegIK of the same model -- they are then bit for bit ``final_ik``'s of the
    returned trunk -- else None)."""
    t, trunk = motion.t, motion.trunk
    n = t.size
    base_pos, base_vel, base_acc = trunk.pos, trunk.vel, trunk.acc
    wb_zmp = None
    wb_history: list[float] = []
    q_last = None
    if iterations > 0:
        from heeltoe_model.finite_difference import first_difference, second_difference
        from heeltoe_model.inverse_kinematics import AnalyticLegIK

        # intermediate passes may graze the reach limit: saturate there, check at the end
        sat = AnalyticLegIK(robot, saturate=True)
        saturated: list[bool] = []
        base_pos, q, wb_zmp, wb_history = whole_body_correction(
            t, trunk.pos, motion.feet, trunk.zmp, kin, sat, iterations, saturated=saturated
        )
        q_last = q if not saturated[-1] and sat.same_model(final_ik) else None
        base_vel = np.column_stack([first_difference(t, base_pos[:, :2]), np.zeros(n)])
        base_acc = np.column_stack([second_difference(t, base_pos[:, :2]), np.zeros(n)])
    return base_pos, base_vel, base_acc, wb_zmp, wb_history, q_last


__all__ = ["UPRIGHT", "WHOLE_BODY_SENSITIVITY", "plan_trunk", "whole_body_correction"]
