"""Toe-off, eq. (4.1) of the transition model (thesis 4.1.2, fig. 4.1 b): the configuration
at the END of double support, and its pitch-limited variant.

Geometry and symbols: :mod:`heeltoe_planner.transition_common`.

**Toe-off, eq. (4.1)** (end of DS).  The FRONT leg is straight with its foot flat; the REAR
foot stands on its toe edge with its ankle at a right angle to the shank (thesis: "θ_3 = π/2",
i.e. ankle joint 0, so the foot pitch is the shank pitch ``φ_i = q1 + q2``).  Unknowns: rear hip
``q1``, rear knee ``q2`` (> 0, bent) and the front leg's angle from the vertical ``β`` (the hip
is ``L sin β`` BEHIND the front ankle).  The rear toe edge has not moved since the rear foot was
flat, so it lies ``l_step - t`` behind the front sole frame, on the ground::

    r1 = l_t sin q1 + l_s sin φ_i - t cos φ_i + a sin φ_i + L sin β - (l_step - t) = 0
    r2 = l_t cos q1 + l_s cos φ_i + t sin φ_i + a cos φ_i - h                   = 0
    r3 = L cos β + a - h                                                         = 0

With ``θ = -q`` and ``a = 0`` these are the thesis' three lines of (4.1), after two fixes:
``(l_1 + l_2)`` is a typo for ``(l_t + l_s)`` (the straight front leg), and the ``θ_1 = 0``,
``θ_3 = π/2`` of the property list name the FRONT knee and the REAR ankle (the unknowns are a
different ``θ_1..θ_3``).  The rear foot's pitch is ``θ_i = φ_i > 0`` (heel up; the thesis'
"θ_i = θ_2 + θ_3" is the same shank angle under its index shuffle) and the height of its sole
frame (the "centre of foot" of eq. 2.7) is ``z_i = t sin θ_i = (1-η) l_f sin θ_i`` -- the thesis
prints ``(1-η) sin θ_i``, which is missing ``l_f`` (and is not a length).

**What (4.1) gives at table 7.1** (l_step = 0.6 m, h = 0.55 m): β = 38.2°, and the ONLY root
with a bent rear knee is a kneeling one -- thigh 35° forward, knee 97° bent, shank and foot
pitched θ_i = 61.9°, z_i = 98.8 mm (the other root hyper-extends the knee by 62°).  The thesis'
sign claims "θ_1, θ_2 < 0" (thigh back AND knee bent) hold for no root at table 7.1: with the hip
only 0.55 m above the ground a right-angled ankle forces the foot to the shank's large
inclination.  Eq. (4.2) then lands the front foot at θ_e = -61.9°.  We report that solution as
it is; the planner limits the pitch it uses (``max_pitch``, see :func:`limit_toe_off`,
:func:`heeltoe_planner.transition.solve_transitions` and :func:`heeltoe_planner.plan.make_plan`)
because at 61.9° the swinging ankle passes its joint limit and the 0.1 s double support would
need ~20 rad/s.
"""

from __future__ import annotations

import math

import numpy as np

from heeltoe_msgs_py.robot import RobotParams
from heeltoe_planner.params import InfeasibleGaitError
from heeltoe_planner.transition_common import (
    KNEE_MAX,
    RESIDUAL_TOL,
    LegPose,
    TransitionConfig,
    fmt,
    solve_least_squares,
    straight_leg_angle,
)


def toe_off_residual(v: np.ndarray, robot: RobotParams, step_length: float, trunk_height: float) -> np.ndarray:
    """Residuals (r1, r2, r3) [m] of eq. (4.1) for unknowns ``v = (q1, q2, β)``."""
    lt, ls, a = robot.thigh_length, robot.shank_length, robot.ankle_height
    t, L, h = robot.toe_offset, robot.leg_length, trunk_height
    q1, q2, beta = v
    phi = q1 + q2
    sp, cp = math.sin(phi), math.cos(phi)
    return np.array(
        [
            lt * math.sin(q1) + ls * sp - t * cp + a * sp + L * math.sin(beta) - (step_length - t),
            lt * math.cos(q1) + ls * cp + t * sp + a * cp - h,
            L * math.cos(beta) + a - h,
        ]
    )


def _toe_off_jac(v: np.ndarray, robot: RobotParams, step_length: float, trunk_height: float) -> np.ndarray:
    lt, ls, a = robot.thigh_length, robot.shank_length, robot.ankle_height
    t, L = robot.toe_offset, robot.leg_length
    q1, q2, beta = v
    phi = q1 + q2
    sp, cp = math.sin(phi), math.cos(phi)
    d1_phi = ls * cp + t * sp + a * cp
    d2_phi = -ls * sp + t * cp - a * sp
    return np.array(
        [
            [lt * math.cos(q1) + d1_phi, d1_phi, L * math.cos(beta)],
            [-lt * math.sin(q1) + d2_phi, d2_phi, 0.0],
            [0.0, 0.0, -L * math.sin(beta)],
        ]
    )


def solve_toe_off(robot: RobotParams, step_length: float, trunk_height: float) -> TransitionConfig:
    """Solve eq. (4.1): the toe-off configuration at the end of double support."""
    beta0 = straight_leg_angle(robot, step_length, trunk_height)
    t, a, L, h = robot.toe_offset, robot.ankle_height, robot.leg_length, trunk_height
    # Rear toe edge relative to the hip with the front leg straight (the known target).
    toe_x = t - step_length + L * math.sin(beta0)
    toe_z = -h
    dist = math.hypot(toe_x, toe_z)
    reach = math.hypot(L + a, t)  # hip -> toe with the knee straight and the ankle at 90 deg
    args = (robot, step_length, trunk_height)
    lower = np.array([-math.pi / 2, 0.0, 0.0])
    upper = np.array([math.pi / 2, KNEE_MAX, math.pi / 2])
    guesses = [(0.2, 0.5, beta0), (0.6, 0.2, beta0), (-0.2, 1.2, beta0), (0.1, 0.05, beta0)]
    res = solve_least_squares(toe_off_residual, _toe_off_jac, guesses, lower, upper, args)
    r = toe_off_residual(res.x, *args)
    q1, q2, beta = (float(v) for v in res.x)
    where = f"step_length = {fmt(step_length)} m, trunk_height = {fmt(h)} m"
    if float(np.max(np.abs(r))) > RESIDUAL_TOL:
        if toe_x > 0.0:
            why = (
                f"with the front leg straight the hip stands {fmt(L * math.sin(beta0))} m behind the front ankle, "
                f"which puts the rear toe {fmt(toe_x)} m AHEAD of the hip: step too short for this trunk height"
            )
        elif dist > reach:
            why = (
                f"with the front leg straight (l_t + l_s = {fmt(L)} m at {math.degrees(beta0):.1f} deg, the hip "
                f"{fmt(L * math.sin(beta0))} m behind the front ankle) the rear toe is {fmt(dist)} m from the "
                f"hip but the rear leg reaches at most {fmt(reach)} m: step too long for the leg"
            )
        else:
            why = (
                "the rear leg cannot put its toe on the ground with its ankle at a right angle to the shank "
                f"(hip -> rear toe {fmt(toe_x)} m in x, {fmt(toe_z)} m in z)"
            )
        raise InfeasibleGaitError(
            f"eq. (4.1) (toe-off) has no solution for {where} (residual {float(np.max(np.abs(r))):.3g} m): {why}"
        )
    phi = q1 + q2
    if phi <= 0.0:
        raise InfeasibleGaitError(
            f"eq. (4.1) (toe-off) for {where} puts the rear foot heel-DOWN (pitch {math.degrees(phi):.1f} deg): with "
            f"the front leg straight the hip stands {fmt(L * math.sin(beta0))} m behind the front ankle but the rear "
            f"toe only {fmt(step_length - t)} m behind it: step too short for this trunk height"
        )
    z_i = t * math.sin(phi)
    hip_x = step_length - L * math.sin(beta)  # relative to the rear sole frame (front one at l_step)
    return TransitionConfig(
        name="toe_off",
        equation="4.1",
        front=LegPose(-beta, 0.0, beta),
        rear=LegPose(q1, q2, 0.0),
        hip_x=hip_x,
        pitch=phi,
        height=z_i,
        residual=r,
        unknowns=np.array(res.x, dtype=float),
        nfev=int(res.nfev),
    )


def limit_toe_off(
    robot: RobotParams, toe: TransitionConfig, step_length: float, trunk_height: float, max_pitch: float
) -> TransitionConfig:
    """The toe-off configuration with the rear foot's pitch limited to ``max_pitch`` [rad].

    The front leg stays straight (eq. 4.1 third line, same β) and the rear toe edge stays on
    the ground ``l_step - t`` behind the front sole frame; the rear foot is pitched by
    ``max_pitch`` and its leg re-solved in closed form (law of cosines, knee bent), the rear
    ankle taking the difference (the "right angle" condition is what the limit gives up).
    Residuals: the rear leg's toe position error (x, z) and eq. (4.1)'s third line [m].
    """
    lt, ls, t, a = robot.thigh_length, robot.shank_length, robot.toe_offset, robot.ankle_height
    L, h = robot.leg_length, trunk_height
    beta = float(toe.unknowns[2])
    toe_x, toe_z = t - step_length + L * math.sin(beta), -h  # rear toe relative to the hip
    phi = float(max_pitch)
    ax = toe_x - t * math.cos(phi) + a * math.sin(phi)  # its ankle point: toe - (t cos φ - a sin φ, -t sin φ - a cos φ)
    az = toe_z + t * math.sin(phi) + a * math.cos(phi)
    d = math.hypot(ax, az)
    c4 = (d * d - lt * lt - ls * ls) / (2.0 * lt * ls)
    if not -1.0 <= c4 <= 1.0:
        raise InfeasibleGaitError(
            f"eq. (4.1) with the toe-off pitch limited to {math.degrees(phi):.1f} deg (step_length = "
            f"{fmt(step_length)} m, trunk_height = {fmt(h)} m): the rear ankle would be {d:.4f} m from the hip, "
            f"out of the leg's reach [{abs(lt - ls)}, {lt + ls}] m"
        )
    knee = math.acos(c4)
    # ankle = (-l_t sin q1 - l_s sin(q1 + q2), -l_t cos q1 - l_s cos(q1 + q2))
    hip = math.atan2(-ax, -az) - math.atan2(ls * math.sin(knee), lt + ls * math.cos(knee))
    ankle = phi - hip - knee
    ex = -lt * math.sin(hip) - ls * math.sin(hip + knee) - ax
    ez = -lt * math.cos(hip) - ls * math.cos(hip + knee) - az
    r = np.array([ex, ez, L * math.cos(beta) + a - h])
    return TransitionConfig(
        name="toe_off",
        equation="4.1 (pitch limited)",
        front=toe.front,
        rear=LegPose(hip, knee, ankle),
        hip_x=toe.hip_x,
        pitch=phi,
        height=t * math.sin(phi),
        residual=r,
        unknowns=np.array([hip, knee, beta]),
        nfev=0,
        limited=True,
    )
