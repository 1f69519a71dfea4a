"""Heel strike, eq. (4.2) of the transition model (thesis 4.1.3, fig. 4.1 a): the configuration
at the START of double support, given the toe-off height z_i.

Geometry and symbols: :mod:`heeltoe_planner.transition_common`.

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

