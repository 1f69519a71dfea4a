"""The two systems of the transition model (thesis 4.1): toe-off, eq. (4.1), at the END of
double support (4.1.2, fig. 4.1 b), with its pitch-limited variant, and heel strike, eq. (4.2),
at the START of double support (4.1.3, fig. 4.1 a), given the toe-off height z_i.  Each solve
returns a :class:`~heeltoe_planner.transition_common.TransitionConfig`.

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

**Heel strike, eq. (4.2)** (start of DS).  The REAR leg is straight with its foot flat; the
FRONT foot touches with its heel edge, pitched toe-up.  Unknowns: front hip ``p1``, knee ``p2``
(> 0), foot pitch ``φ_e = p1 + p2 + p3`` (ankle ``p3``; the thesis writes ``θ_1 + θ_2 - θ_3``,
a sign slip against eq. 2.5's ``θ_h + θ_k + θ_a``) and the rear leg's angle ``γ`` (the hip is
``L sin γ`` AHEAD of the rear ankle).  The front heel edge is where it will stay while the foot
rotates down, ``e`` behind the front sole frame, so ``l_step - e`` ahead of the rear one::

    r1 = -l_t sin p1 - l_s sin(p1+p2) - e cos φ_e - a sin φ_e + L sin γ - (l_step - e) = 0
    r2 =  l_t cos p1 + l_s cos(p1+p2) - e sin φ_e + a cos φ_e - h                    = 0
    r3 =  L cos γ + a - h                                                             = 0
    r4 = -e sin φ_e - z_i                                                             = 0

The thesis' right-hand side of the first line, ``l_step - l_f + η l_f = l_step - (1-η) l_f``,
is the TOE arm; geometrically it must be the heel arm, ``l_step - η l_f`` (the two agree only
at the thesis' η = 0.5).  Likewise the last line, printed ``(1-η) l_f sin(...) = z_i``: the
front foot rotates about its heel, so its sole frame is ``e sin|φ_e| = η l_f sin|θ_e|`` above the
ground.  Its meaning is continuity -- the swing foot's height at heel strike equals its height at
toe-off, ``z_e = z_i`` (which is what lets the thesis keep the swing foot at constant height in
eq. 4.4) -- and the heel-strike pitch is ``θ_e = φ_e < 0`` (toe up).  The thesis' final
``z_e = (1-η) l_f sin θ_e`` is again the heel arm at η = 0.5.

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

from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError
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


def heel_strike_residual(
    v: np.ndarray, robot: RobotParams, step_length: float, trunk_height: float, z_i: float
) -> np.ndarray:
    """Residuals (r1..r4) [m] of eq. (4.2) for unknowns ``v = (p1, p2, φ_e, γ)``."""
    lt, ls, a = robot.thigh_length, robot.shank_length, robot.ankle_height
    e, L, h = -robot.heel_offset, robot.leg_length, trunk_height
    p1, p2, phi, gamma = v
    sp, cp = math.sin(phi), math.cos(phi)
    return np.array(
        [
            -lt * math.sin(p1) - ls * math.sin(p1 + p2) - e * cp - a * sp + L * math.sin(gamma) - (step_length - e),
            lt * math.cos(p1) + ls * math.cos(p1 + p2) - e * sp + a * cp - h,
            L * math.cos(gamma) + a - h,
            -e * sp - z_i,
        ]
    )


def _heel_strike_jac(
    v: np.ndarray, robot: RobotParams, step_length: float, trunk_height: float, z_i: float
) -> np.ndarray:
    lt, ls, a = robot.thigh_length, robot.shank_length, robot.ankle_height
    e, L = -robot.heel_offset, robot.leg_length
    p1, p2, phi, gamma = v
    sp, cp = math.sin(phi), math.cos(phi)
    c12, s12 = math.cos(p1 + p2), math.sin(p1 + p2)
    return np.array(
        [
            [-lt * math.cos(p1) - ls * c12, -ls * c12, e * sp - a * cp, L * math.cos(gamma)],
            [-lt * math.sin(p1) - ls * s12, -ls * s12, -e * cp - a * sp, 0.0],
            [0.0, 0.0, 0.0, -L * math.sin(gamma)],
            [0.0, 0.0, -e * cp, 0.0],
        ]
    )


def solve_heel_strike(robot: RobotParams, step_length: float, trunk_height: float, z_i: float) -> TransitionConfig:
    """Solve eq. (4.2): the heel-strike configuration at the start of double support."""
    gamma0 = straight_leg_angle(robot, step_length, trunk_height)
    e, a, L, h = -robot.heel_offset, robot.ankle_height, robot.leg_length, trunk_height
    where = f"step_length = {fmt(step_length)} m, trunk_height = {fmt(h)} m"
    if z_i > e:
        raise InfeasibleGaitError(
            f"eq. (4.2) last line η l_f sin|θ_e| = z_i: for {where} the toe-off height z_i = {fmt(z_i)} m exceeds "
            f"the heel arm η l_f = {fmt(e)} m, so the front foot cannot land on its heel at that height"
        )
    phi0 = -math.asin(z_i / e)
    args = (robot, step_length, trunk_height, z_i)
    lower = np.array([-math.pi / 2, 0.0, -math.pi / 2, 0.0])
    upper = np.array([math.pi / 2, KNEE_MAX, 0.0, math.pi / 2])
    guesses = [(-0.4, 0.6, phi0, gamma0), (-0.1, 0.2, phi0, gamma0), (-0.8, 1.2, phi0, gamma0), (0.2, 0.05, phi0, gamma0)]
    res = solve_least_squares(heel_strike_residual, _heel_strike_jac, guesses, lower, upper, args)
    r = heel_strike_residual(res.x, *args)
    p1, p2, phi, gamma = (float(v) for v in res.x)
    if float(np.max(np.abs(r))) > RESIDUAL_TOL:
        # Front ankle relative to the hip with the rear leg straight and the heel on the ground.
        ax = step_length - e + e * math.cos(phi0) - L * math.sin(gamma0)
        az = -h + e * math.sin(-phi0)
        dist = math.hypot(ax, az + a)
        why = (
            f"with the rear leg straight the front ankle is {fmt(dist)} m from the hip but the leg reaches "
            f"{fmt(L)} m: step too long for the leg" if dist > L else "the front leg cannot reach its heel pose"
        )
        raise InfeasibleGaitError(
            f"eq. (4.2) (heel strike) has no solution for {where} (residual {float(np.max(np.abs(r))):.3g} m): {why}"
        )
    hip_x = L * math.sin(gamma)
    return TransitionConfig(
        name="heel_strike",
        equation="4.2",
        front=LegPose(p1, p2, phi - p1 - p2),
        rear=LegPose(gamma, 0.0, -gamma),
        hip_x=hip_x,
        pitch=phi,
        height=-e * math.sin(phi),
        residual=r,
        unknowns=np.array(res.x, dtype=float),
        nfev=int(res.nfev),
    )

