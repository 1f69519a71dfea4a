"""The plan's joints (steps 6-7 of :func:`heeltoe_planner.plan.make_plan`; thesis 6.4-6.5).

Sole targets relative to the upright trunk (``R = Ry(φ)``, ``p = p_sole - p_trunk``), the leg IK
of all samples (6.4), the FK check of every answer against :data:`IK_POSITION_TOLERANCE` /
:data:`IK_ORIENTATION_TOLERANCE` (an error naming the sample, leg and phase when one misses), and
the joint velocities of eq. (6.12)-(6.13), ``q̇ = J(q)⁻¹ [v_sole - v_trunk; (0, φ̇, 0)]``, in a
closed form decoupled at the hip point (the damped inverse near the straight knee).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError, WalkParams
from heeltoe_msgs_py.contract import SIDES
from heeltoe_planner.gait import Gait
from heeltoe_planner.swing import (
    FootTrajectory,
)


def solve_leg(ik_solver: Any, side: str, R: np.ndarray, p_rel: np.ndarray) -> tuple[np.ndarray, bool]:
    """One leg's IK over every sample: (joint angles, whether a sample saturated) -- False for a
    solver without saturation flags (``solve_many_flagged``)."""
    flagged = getattr(ik_solver, "solve_many_flagged", None)
    if flagged is not None:
        q, sat = flagged(side, R, p_rel)
        return q, bool(sat)
    return ik_solver.solve_many(side, R, p_rel), False

def _sole_targets(sole: np.ndarray, trunk_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R (N,3,3), p (N,3)) of a sole relative to the upright trunk."""
    n = sole.shape[0]
    c, s = np.cos(sole[:, 3]), np.sin(sole[:, 3])
    R = np.zeros((n, 3, 3))
    R[:, 0, 0], R[:, 0, 2], R[:, 1, 1], R[:, 2, 0], R[:, 2, 2] = c, s, 1.0, -s, c
    p = sole[:, :3] - trunk_pos
    return R, p


KNEE_SINGULAR = 0.02  # [rad] below this knee bend the damped inverse of joint_velocities is used


def leg_trig(q6: np.ndarray) -> dict[str, np.ndarray]:
    """The sines and cosines of one leg's joint angles (N, 6) that :func:`_fk_errors` and
    :func:`_joint_velocities` both need (computed once for both): c1, s1, c2, s2, c6, s6 of the
    hip yaw / roll and ankle roll, sa, ca of the hip pitch, sb, cb of b = q3 + q4, sp, cp of
    φ = b + q5."""
    q1, q2, q3, q4, q5, q6_ = (np.ascontiguousarray(q6[:, i]) for i in range(6))
    b = q3 + q4
    phi = b + q5
    return {
        "c1": np.cos(q1), "s1": np.sin(q1), "c2": np.cos(q2), "s2": np.sin(q2), "c6": np.cos(q6_), "s6": np.sin(q6_),
        "sa": np.sin(q3), "ca": np.cos(q3), "sb": np.sin(b), "cb": np.cos(b), "sp": np.sin(phi), "cp": np.cos(phi),
    }


def _joint_velocities(
    kin: Any, side: str, q6: np.ndarray, twist: np.ndarray, trig: dict[str, np.ndarray] | None = None
) -> np.ndarray:
    """Eq. (6.13) ``q̇ = J⁻¹ ẋ`` for all samples, and the damped inverse of
    :func:`heeltoe_model.joint_velocities.damped_inverse_solve` where the knee is nearly
    straight (the leg's only singularity).  Same result as
    :func:`~heeltoe_model.joint_velocities.leg_joint_velocities_many` (to rounding).

    ``J q̇ = ẋ`` is solved in closed form, decoupled at the hip point h (the three hip axes meet
    there): in the hip-pitch frame A = Rz(q1) Rx(q2), the foot-fixed point at h moves with
    ``v_h = v - ω × (p - h)``, which only the knee and the ankle joints produce -- ankle roll
    alone along y (``q̇6 = -v_h,y / (X sin φ + Z cos φ)``, (X, 0, Z) = h - ankle) and knee and
    ankle pitch in x, z (a 2x2 system with determinant ``-l_t l_s sin q4``); the hip rates
    then follow from ``ω`` minus the lower joints' share (``z1 = (0, sin q2, cos q2)``,
    ``z2 = e_x``, ``z3 = e_y`` in that frame)."""
    from heeltoe_model.joint_velocities import damped_inverse_solve

    g = kin.geometry
    lt, ls, ah = g.thigh_length, g.shank_length, g.ankle_height
    tr = leg_trig(q6) if trig is None else trig
    c1, s1, c2, s2, c6, s6 = tr["c1"], tr["s1"], tr["c2"], tr["s2"], tr["c6"], tr["s6"]
    sa, ca, sb, cb, sp, cp = tr["sa"], tr["ca"], tr["sb"], tr["cb"], tr["sp"], tr["cp"]
    # A's columns: ax = (c1, s1, 0), ay = (-s1 c2, c1 c2, s2), az = (s1 s2, -c1 s2, c2); x' = Aᵀ x
    v0, v1, v2, w0, w1, w2 = (twist[:, i] for i in range(6))

    def to_a(x0: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return c1 * x0 + s1 * x1, -s1 * c2 * x0 + c1 * c2 * x1 + s2 * x2, s1 * s2 * x0 - c1 * s2 * x1 + c2 * x2

    vx, vy, vz = to_a(v0, v1, v2)
    wx, wy, wz = to_a(w0, w1, w2)
    X = lt * sa + ls * sb  # h - ankle = (X, 0, Z) in A
    Z = lt * ca + ls * cb
    ux, uy, uz = -X - ah * sp * c6, ah * s6, -Z - ah * cp * c6  # sole - h in A
    hx = vx - (wy * uz - wz * uy)  # v_h = v - ω × (sole - h)
    hy = vy - (wz * ux - wx * uz)
    hz = vz - (wx * uy - wy * ux)
    d6 = -hy / (sp * X + cp * Z)
    det = lt * (sa * Z - ca * X)
    d4 = (-X * hx - Z * hz) / det
    d5 = (lt * ca * hz + lt * sa * hx) / det
    rx, ry, rz = wx - cp * d6, wy - d4 - d5, wz + sp * d6  # ω minus the knee's and ankle's share
    d1 = rz / c2
    out = np.stack([d1, rx, ry - s2 * d1, d4, d5, d6], axis=1)
    near = np.abs(q6[:, 3]) < KNEE_SINGULAR
    if np.any(near):
        out[near] = damped_inverse_solve(kin.leg_jacobian_many(side, q6[near]), twist[near])
    return out


IK_POSITION_TOLERANCE = 1e-3  # [m] a plan whose FK(q) misses a sole target by more is refused
IK_ORIENTATION_TOLERANCE = 0.01  # [rad] the same for the sole orientation (geodesic angle)


def _fk_errors(
    kin: Any, side: str, q6: np.ndarray, R: np.ndarray, p: np.ndarray, trig: dict[str, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """|FK(q)_p - p| [m] and the geodesic angle between FK(q)_R and R [rad], per sample (N,).

    FK is :meth:`heeltoe_model.leg_geometry.LegGeometry.fk_many`'s closed form (module
    docstring of :mod:`heeltoe_model.kinematics`: ``R = A B``, ``p = h + A u`` with
    ``A = Rz(q1) Rx(q2)``, ``B = Ry(φ) Rx(q6)``), written on (N,) columns; the angle from
    ``M = R_fkᵀ R = Bᵀ (Aᵀ R)``: ``atan2(|vee(M - Mᵀ)| / 2, (tr M - 1) / 2)``, accurate near 0."""
    g = kin.geometry
    lt, ls, ah, hy = g.thigh_length, g.shank_length, g.ankle_height, g.hip_y[side]
    tr = leg_trig(q6) if trig is None else trig
    c1, s1, c2, s2, c6, s6, cp, sp = tr["c1"], tr["s1"], tr["c2"], tr["s2"], tr["c6"], tr["s6"], tr["cp"], tr["sp"]
    ux = -lt * tr["sa"] - ls * tr["sb"] - ah * sp * c6
    uy = ah * s6
    uz = -lt * tr["ca"] - ls * tr["cb"] - ah * cp * c6
    # A = [[c1, -s1 c2, s1 s2], [s1, c1 c2, -c1 s2], [0, s2, c2]]
    a00, a01, a02, a10, a11, a12, a21, a22 = c1, -s1 * c2, s1 * s2, s1, c1 * c2, -c1 * s2, s2, c2
    ex = a00 * ux + a01 * uy + a02 * uz - p[:, 0]
    ey = hy + a10 * ux + a11 * uy + a12 * uz - p[:, 1]
    ez = a21 * uy + a22 * uz - p[:, 2]
    dp = np.sqrt(ex * ex + ey * ey + ez * ez)
    # N = Aᵀ R (rows i of Aᵀ = columns of A)
    Rc = [[np.ascontiguousarray(R[:, i, j]) for j in range(3)] for i in range(3)]
    N0 = [a00 * Rc[0][j] + a10 * Rc[1][j] for j in range(3)]
    N1 = [a01 * Rc[0][j] + a11 * Rc[1][j] + a21 * Rc[2][j] for j in range(3)]
    N2 = [a02 * Rc[0][j] + a12 * Rc[1][j] + a22 * Rc[2][j] for j in range(3)]
    # B = [[cp, sp s6, sp c6], [0, c6, -s6], [-sp, cp s6, cp c6]]; M = Bᵀ N, row i of Bᵀ = column i of B
    M0 = [cp * N0[j] - sp * N2[j] for j in range(3)]
    M1 = [sp * s6 * N0[j] + c6 * N1[j] + cp * s6 * N2[j] for j in range(3)]
    M2 = [sp * c6 * N0[j] - s6 * N1[j] + cp * c6 * N2[j] for j in range(3)]
    c = 0.5 * (M0[0] + M1[1] + M2[2] - 1.0)  # cos θ
    k0, k1, k2 = M2[1] - M1[2], M0[2] - M2[0], M1[0] - M0[1]
    return dp, np.arctan2(0.5 * np.sqrt(k0 * k0 + k1 * k1 + k2 * k2), c)  # θ, accurate near 0 too


def _ik_failure(
    err: Exception, side: str, plan_t: np.ndarray, gait: Gait, p_rel: np.ndarray, robot: RobotParams, params: WalkParams
) -> InfeasibleGaitError:
    """An InfeasibleGaitError that says when and in which phase the leg fails."""
    import re

    hip = robot.hip_offsets[side]
    d = np.linalg.norm(p_rel - hip, axis=1)
    m = re.search(r"sample (\d+) of", str(err))
    k = int(m.group(1)) if m else int(np.argmax(d))
    ph = gait.phase_at(float(plan_t[k]))
    return InfeasibleGaitError(
        f"inverse kinematics (6.4, ik_method = {params.ik_method}) fails for the {side} leg with "
        f"step_length = {params.step_length} m, trunk_height = {params.trunk_height} m, "
        f"step_time = {params.step_time} s, double_support_ratio = {params.double_support_ratio}: {err} "
        f"(first failure at t = {plan_t[k]:.3f} s, {ph.kind} phase of step {ph.step_index}, hip-ankle distance "
        f"{d[k]:.3f} m vs l_t + l_s = {robot.leg_length:.3f} m)"
    )


def _ik_all(
    ik_solver: Any, feet: Mapping[str, FootTrajectory], base_pos: np.ndarray, rotations: dict[str, np.ndarray] | None = None,
    saturated: list[bool] | None = None,
) -> np.ndarray:
    """IK of both legs; ``rotations``: the sole orientations of :func:`_sole_targets` per side,
    filled on the first call and reused (they depend on the feet only, not on the trunk);
    ``saturated``: gets whether the solver saturated a sample of either leg (its
    ``solve_many_flagged``; False for a solver without it)."""
    q = np.zeros((base_pos.shape[0], 12))
    any_saturated = False
    for j, side in enumerate(SIDES):
        if rotations is not None and side in rotations:
            R, p_rel = rotations[side], feet[side].pose[:, :3] - base_pos
        else:
            R, p_rel = _sole_targets(feet[side].pose, base_pos)
            if rotations is not None:
                rotations[side] = R
        q[:, 6 * j : 6 * j + 6], sat = solve_leg(ik_solver, side, R, p_rel)
        any_saturated |= sat
    if saturated is not None:
        saturated.append(any_saturated)
    return q


def _legs_ik(
    ik_solver: Any, kin: Any, feet: Mapping[str, Any], base_pos: np.ndarray, t: np.ndarray, gait: Any,
    robot: RobotParams, params: WalkParams, known: np.ndarray | None = None,
) -> tuple[np.ndarray, dict[str, float], dict[str, Any]]:
    """Joint angles q (n, 12) by the legs' IK (6.4) of the sole targets relative to the trunk,
    each checked by FK against :data:`IK_POSITION_TOLERANCE` / :data:`IK_ORIENTATION_TOLERANCE`,
    and the worst miss {"position" [m], "orientation" [rad]}; raises InfeasibleGaitError naming
    the sample, the leg and the miss.  ``known``: ``ik_solver``'s answer for these targets,
    already computed (the whole-body correction's last pass), checked but not solved again.
    Also returns each leg's :func:`leg_trig` (side -> dict, for :func:`_legs_joint_velocities`)."""
    from heeltoe_model.inverse_kinematics import IKError

    n = t.size
    q = np.zeros((n, 12))
    ik_err = {"position": 0.0, "orientation": 0.0}
    trig: dict[str, Any] = {}
    for j, side in enumerate(SIDES):
        R, p_rel = _sole_targets(feet[side].pose, base_pos)
        try:
            q[:, 6 * j : 6 * j + 6] = ik_solver.solve_many(side, R, p_rel) if known is None else known[:, 6 * j : 6 * j + 6]
        except IKError as err:
            raise _ik_failure(err, side, t, gait, p_rel, robot, params) from err
        tr = trig[side] = leg_trig(q[:, 6 * j : 6 * j + 6])
        dp, dr = _fk_errors(kin, side, q[:, 6 * j : 6 * j + 6], R, p_rel, tr)
        ik_err["position"] = max(ik_err["position"], float(np.max(dp)))
        ik_err["orientation"] = max(ik_err["orientation"], float(np.max(dr)))
        bad = np.flatnonzero((dp > IK_POSITION_TOLERANCE) | (dr > IK_ORIENTATION_TOLERANCE))
        if bad.size:
            k = int(bad[0])
            raise _ik_failure(
                IKError(
                    f"sample {k} of {n}: FK(q) misses the {side}sole target by {1e3 * dp[k]:.3f} mm / "
                    f"{dr[k]:.4f} rad (tolerance {1e3 * IK_POSITION_TOLERANCE:g} mm / {IK_ORIENTATION_TOLERANCE:g} "
                    f"rad; {bad.size} samples miss)"
                ),
                side, t, gait, p_rel, robot, params,
            )
    return q, ik_err, trig


def _legs_joint_velocities(
    kin: Any, feet: Mapping[str, Any], q: np.ndarray, base_vel: np.ndarray, trig: Mapping[str, Any] | None = None
) -> np.ndarray:
    """Joint velocities (6.12)-(6.13) of both legs from the soles' twist relative to the trunk
    (``trig``: each leg's :func:`leg_trig` of ``q``, if already computed)."""
    n = q.shape[0]
    dq = np.zeros((n, 12))
    for j, side in enumerate(SIDES):
        f = feet[side]
        twist = np.zeros((n, 6))
        twist[:, :3] = f.vel[:, :3] - base_vel
        twist[:, 4] = f.vel[:, 3]
        tr = None if trig is None else trig.get(side)
        dq[:, 6 * j : 6 * j + 6] = _joint_velocities(kin, side, q[:, 6 * j : 6 * j + 6], twist, tr)
    return dq
