"""Foot trajectories of the three-mass model (thesis 4.2, eq. 4.5, 4.8-4.9) in REP-103 terms.

Each foot's ``<side>sole`` frame moves in its sagittal plane (y constant, eq. 3.3): its pose is
``(x, y, z, φ)`` in ``odom`` with the pitch ``φ`` positive about +y (heel up).  A point fixed in
the sole frame at ``(ξ, ζ)`` (ξ along the foot, ζ up from the sole) is at

    x(ξ, ζ) = x + ξ cos φ + ζ sin φ,      z(ξ, ζ) = z - ξ sin φ + ζ cos φ

so the toe edge is ``ξ = t = (1-η) l_f``, the heel edge ``ξ = -e = -η l_f`` and the ankle (the
three-mass model's foot mass, the "centre of foot" of eq. 2.7) ``(0, a)`` with ``a`` the ankle
height (0 for the thesis' robot).

Per phase of the :class:`~heeltoe_planner.gait.Gait`, with ``τ = (t - t0) / (t1 - t0)``:

* **flat** (start, end, the support foot in SS, both feet of the last DS, every DS of the
  flat-foot baseline): the sole frame on its footstep, ``z = φ = 0``.
* **DS, rear foot -- rotation about its toe edge** (eq. 4.8 first line): the toe stays at
  ``x_F + t`` on the ground and the pitch goes ``0 -> θ_i``, so
  ``x = x_F + t (1 - cos φ)``, ``z = t sin φ``.
* **DS, front foot -- rotation about its heel edge** (eq. 4.8 second line): the heel stays at
  ``x_G - e`` and the pitch goes ``θ_e -> 0``, so ``x = x_G - e (1 - cos φ)``, ``z = -e sin φ``.

  Eq. (4.8) as printed has the two pivots swapped (``x_1 = x_1^0 + ½ l_f cos θ_1`` puts the
  support foot's centre AHEAD of its pivot, i.e. rotating about its heel, and the swing foot
  about its toe), contradicting 2.3.5 and the transition model (heel strike in front, toe-off
  behind); the boundary conditions under (4.9) also swap θ_i and θ_e.  We follow the
  geometry.  Eq. (4.9) makes the angles linear in time; a linear angle has a jump of angular
  velocity at both ends of DS, i.e. a Dirac impulse in the feet's z acceleration (the z terms
  of eq. 4.7) and a foot that lands at full speed.  We keep (4.9)'s boundary values and replace
  the linear law by the quintic blend ``σ(τ) = 10τ³ - 15τ⁴ + 6τ⁵`` (``σ' = σ'' = 0`` at both
  ends), so the feet's accelerations are continuous and the three-mass ZMP equation can be
  met sample by sample.
* **SS, swing foot** from its lift-off pose A (toe-off pose, or flat for the first step) to its
  landing pose B (heel-strike pose, or flat for the last step, which closes beside the other
  foot).  x follows eq. (4.5)'s cosine -- applied to the velocity, ``ẋ ∝ 1 - cos(2πτ)``, i.e.
  the cycloid ``c(τ) = τ - sin(2πτ)/(2π)`` -- so that the swing starts and ends with zero
  velocity AND acceleration and joins the DS rotations C²; the thesis' ``A cos(ωt + φ)`` on the
  position itself would leave a jump of ``Δx π² / (2 t_ss²)`` in acceleration at lift-off and
  landing.  The pitch blends ``φ_A -> φ_B`` with the same ``c(τ)`` and the height is

      z(τ) = z_A + (z_B - z_A) c(τ) + H b(τ),      b(τ) = 64 τ³ (1 - τ)³

  with the lift ``H`` (``swing_height``, 0 at both ends with two zero derivatives, 1 at mid
  swing).  The thesis keeps the swing foot at constant height z_e (eq. 4.4); ``z_A = z_i =
  z_e = z_B`` makes our profile that plus the lift, which gives ground clearance.
  No point of the sole goes below the ground: the sole's height is linear in ξ, so its lowest
  point is the heel or the toe edge, which :func:`lowest_sole_height` reports.

Every trajectory is evaluated in closed form with its first and second time derivatives.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from heeltoe_model.footstep import LEFT, RIGHT
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import PlanningError
from heeltoe_planner.gait import Gait, Phase
from heeltoe_planner.transition import TransitionSolution

SWING_HEIGHT = 0.05  # H: lift of the swing foot above the line between its end poses [m]

CONTACT_SWING = 0  # in the air
CONTACT_FLAT = 1  # whole sole on the ground
CONTACT_HEEL = 2  # on the heel edge (front foot in DS)
CONTACT_TOE = 3  # on the toe edge (rear foot in DS)


@dataclass(frozen=True)
class FootTrajectory:
    """Sole-frame trajectory of one foot at the sample times ``t``.

    pose (N, 4): x, y, z [m], pitch [rad] in odom; vel, acc (N, 4): their first and second time
    derivatives [m/s, rad/s] / [m/s², rad/s²]; contact (N,): CONTACT_* codes.
    """

    side: str
    t: np.ndarray
    pose: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    contact: np.ndarray

    def point(self, xi: float, zeta: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration (N, 3) of the sole-frame point (ξ, 0, ζ) [m]."""
        x, y, z, ph = self.pose.T
        dx, dy, dz, dph = self.vel.T
        ddx, ddy, ddz, ddph = self.acc.T
        c, s = np.cos(ph), np.sin(ph)
        # offset o = (ξ c + ζ s, -ξ s + ζ c); do/dφ = (-ξ s + ζ c, -ξ c - ζ s) = (o_z, -o_x)
        ox, oz = xi * c + zeta * s, -xi * s + zeta * c
        pos = np.stack([x + ox, y, z + oz], axis=1)
        vel = np.stack([dx + oz * dph, dy, dz - ox * dph], axis=1)
        acc = np.stack(
            [ddx + oz * ddph - ox * dph * dph, ddy, ddz - ox * ddph - oz * dph * dph], axis=1
        )
        return pos, vel, acc

    def height(self, xi: float, zeta: float = 0.0) -> np.ndarray:
        """Height (N,) [m] of the sole-frame point (ξ, 0, ζ): :meth:`point`'s z, the same operations."""
        ph = self.pose[:, 3]
        return self.pose[:, 2] + (-xi * np.sin(ph) + zeta * np.cos(ph))


# ---- blend profiles (value, first, second derivative in τ) ------------------------------------
def quintic(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """σ(τ) = 10τ³ - 15τ⁴ + 6τ⁵ and its τ-derivatives (DS rotation law replacing eq. 4.9)."""
    t2 = tau * tau
    return (
        t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2),
        30.0 * t2 * (1.0 - tau) ** 2,
        60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau),
    )


def cycloid(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """c(τ) = τ - sin(2πτ)/(2π): eq. (4.5)'s cosine as the velocity profile, c' = 1 - cos(2πτ)."""
    w = 2.0 * math.pi
    return tau - np.sin(w * tau) / w, 1.0 - np.cos(w * tau), w * np.sin(w * tau)


def bump(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """b(τ) = 64 τ³ (1-τ)³ (b(½) = 1; b, b', b'' vanish at τ = 0, 1)."""
    u = 1.0 - tau
    return (
        64.0 * tau**3 * u**3,
        192.0 * tau**2 * u**2 * (u - tau),
        384.0 * tau * u * (u * u - 3.0 * tau * u + tau * tau),
    )


@dataclass(frozen=True)
class EdgePose:
    """A foot pose resting on an edge (or flat): sole frame x, z [m] and pitch [rad]."""

    x: float
    z: float
    pitch: float


def toe_off_pose(robot: RobotParams, x_foot: float, pitch: float) -> EdgePose:
    """Foot on its toe edge (which stays at x_foot + t) with pitch φ >= 0 (eq. 4.8, rear foot)."""
    t = robot.toe_offset
    return EdgePose(x_foot + t * (1.0 - math.cos(pitch)), t * math.sin(pitch), pitch)


def heel_strike_pose(robot: RobotParams, x_foot: float, pitch: float) -> EdgePose:
    """Foot on its heel edge (which stays at x_foot - e) with pitch φ <= 0 (eq. 4.8, front foot)."""
    e = -robot.heel_offset
    return EdgePose(x_foot - e * (1.0 - math.cos(pitch)), -e * math.sin(pitch), pitch)


def edge_rotation(
    robot: RobotParams, phi0: float, phi1: float, about: str, tau: np.ndarray, dur: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A foot rotating about its toe ('toe') or heel ('heel') edge with the pitch φ0 -> φ1 on the
    quintic σ(τ) (eq. 4.8): rows (s, z, φ) and their first and second time derivatives, s the
    sole frame's shift along the foot from where it stands flat and z its height [m, rad]."""
    s, ds, dds = quintic(tau)
    phi = phi0 + (phi1 - phi0) * s
    dphi = (phi1 - phi0) * ds / dur
    ddphi = (phi1 - phi0) * dds / (dur * dur)
    c, sn = np.cos(phi), np.sin(phi)
    if about == "toe":
        arm = robot.toe_offset  # s = t (1 - cos φ), z = t sin φ
        x = arm * (1.0 - c)
        dx = arm * sn * dphi
        ddx = arm * (c * dphi**2 + sn * ddphi)
        z = arm * sn
        dz = arm * c * dphi
        ddz = arm * (-sn * dphi**2 + c * ddphi)
    else:
        arm = -robot.heel_offset  # s = -e (1 - cos φ), z = -e sin φ
        x = -arm * (1.0 - c)
        dx = -arm * sn * dphi
        ddx = -arm * (c * dphi**2 + sn * ddphi)
        z = -arm * sn
        dz = -arm * c * dphi
        ddz = -arm * (-sn * dphi**2 + c * ddphi)
    return np.stack([x, z, phi]), np.stack([dx, dz, dphi]), np.stack([ddx, ddz, ddphi])


def _rotation(
    robot: RobotParams, x_foot: float, phi0: float, phi1: float, about: str, tau: np.ndarray, dur: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose (x, z, φ), derivatives for a rotation about the toe ('toe') or heel ('heel') edge:
    x = x_F + t (1 - cos φ) about the toe, x = x_G - e (1 - cos φ) about the heel."""
    v, d1, d2 = edge_rotation(robot, phi0, phi1, about, tau, dur)
    v[0] = x_foot + v[0]
    return v, d1, d2


def cycloid_blend(
    ends: Sequence[tuple[float, float, float]], tau: np.ndarray, dur: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per coordinate ``(v0, v1, lift)`` of ``ends``: ``v0 + (v1 - v0) c(τ) + lift b(τ)`` (the
    swing of eq. 4.5 with the cycloid and the lift bump) and its first and second time
    derivatives; rows in the order of ``ends``."""
    c, dc, ddc = cycloid(tau)
    bb, db, ddb = bump(tau)
    vals, d1, d2 = [], [], []
    for v0, v1, lift in ends:
        vals.append(v0 + (v1 - v0) * c + lift * bb)
        d1.append(((v1 - v0) * dc + lift * db) / dur)
        d2.append(((v1 - v0) * ddc + lift * ddb) / (dur * dur))
    return np.stack(vals), np.stack(d1), np.stack(d2)


def _swing(
    a: EdgePose, b: EdgePose, height: float, tau: np.ndarray, dur: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return cycloid_blend(((a.x, b.x, 0.0), (a.z, b.z, height), (a.pitch, b.pitch, 0.0)), tau, dur)


def phase_selections(idx: np.ndarray, n_phases: int) -> list[slice | np.ndarray | None]:
    """Per phase k, the samples with ``idx == k``: a slice when ``idx`` is sorted (a sample grid in
    time order: each phase a contiguous run), else an index array; None for a phase without samples."""
    out: list[slice | np.ndarray | None] = []
    if idx.size == 0 or np.all(idx[1:] >= idx[:-1]):
        ks = np.arange(n_phases)
        lo, hi = np.searchsorted(idx, ks, side="left"), np.searchsorted(idx, ks, side="right")
        return [slice(int(a), int(b)) if b > a else None for a, b in zip(lo, hi)]
    for k in range(n_phases):
        sel = np.flatnonzero(idx == k)
        out.append(sel if sel.size else None)
    return out


def phase_samples(gait: Gait, t: np.ndarray) -> list[tuple[int, Phase, slice | np.ndarray, float, np.ndarray]]:
    """Per phase k of ``gait`` that has samples among ``t`` (N,) [s]: ``(k, phase, its samples
    (:func:`phase_selections`), duration t1 - t0 [s], τ = (t - t0) / (t1 - t0) clipped to [0, 1])``."""
    idx = np.atleast_1d(gait.phase_index(t))
    selections = phase_selections(idx, len(gait.phases))
    out = []
    for k, ph in enumerate(gait.phases):
        sel = selections[k]
        if sel is None:
            continue
        dur = ph.t1 - ph.t0
        out.append((k, ph, sel, dur, np.clip((t[sel] - ph.t0) / dur, 0.0, 1.0)))
    return out


def foot_trajectories(
    gait: Gait,
    t: np.ndarray,
    transition: TransitionSolution | None,
    swing_height: float = SWING_HEIGHT,
) -> dict[str, FootTrajectory]:
    """Both feet's sole trajectories at times ``t`` (N,) [s].

    ``transition`` None gives the flat-foot baseline (feet lift and land flat, no rotation in
    DS); otherwise its θ_i / θ_e set the toe-off and heel-strike pitches of every step whose DS
    has the feet ``l_step`` apart (all but the last, which closes the feet side by side).
    """
    if not (math.isfinite(swing_height) and swing_height >= 0.0):
        raise PlanningError(f"swing_height = {swing_height} m must be >= 0")
    robot = gait.robot
    t = np.asarray(t, dtype=float)
    n = t.size
    y_of = {s: gait.footsteps[s][0].y for s in (LEFT, RIGHT)}
    out: dict[str, FootTrajectory] = {}
    heel_toe = transition is not None
    th_i = transition.theta_i if transition is not None else 0.0
    th_e = transition.theta_e if transition is not None else 0.0

    def rotating_ds(ph_index: int) -> bool:
        ph = gait.phases[ph_index]
        return heel_toe and ph.kind == "ds" and not ph.last_step

    samples = phase_samples(gait, t)
    for side in (LEFT, RIGHT):
        pose = np.zeros((n, 4))
        vel = np.zeros((n, 4))
        acc = np.zeros((n, 4))
        contact = np.full(n, CONTACT_FLAT, dtype=int)
        pose[:, 1] = y_of[side]
        # the phases by kind; each kind's samples in one call of its profile (the operations are
        # element by element, so per-sample ends and durations give the per-phase numbers)
        rows: dict[str, list[tuple[Any, np.ndarray, float, tuple[float, ...]]]] = {"swing": [], "toe": [], "heel": [], "flat": []}
        for k, ph, sel, dur, tau in samples:
            if ph.kind == "ss" and ph.swing == side:
                assert ph.swing_from is not None and ph.swing_to is not None
                prev_rot = k > 0 and rotating_ds(k - 1)
                a = (
                    toe_off_pose(robot, ph.swing_from.x, th_i) if prev_rot else EdgePose(ph.swing_from.x, 0.0, 0.0)
                )
                b = (
                    heel_strike_pose(robot, ph.swing_to.x, th_e)
                    if heel_toe and not ph.last_step
                    else EdgePose(ph.swing_to.x, 0.0, 0.0)
                )
                rows["swing"].append((sel, tau, dur, (a.x, b.x, a.z, b.z, a.pitch, b.pitch)))
            elif rotating_ds(k):
                assert ph.rear is not None and ph.front is not None
                if ph.rear.side == side:
                    rows["toe"].append((sel, tau, dur, (ph.rear.x,)))
                else:
                    rows["heel"].append((sel, tau, dur, (ph.front.x,)))
            else:
                rows["flat"].append((sel, tau, dur, (ph.feet[side].x,)))
        _fill_side(robot, rows, n, (pose, vel, acc, contact), (th_i, th_e, swing_height))
        out[side] = FootTrajectory(side, t, pose, vel, acc, contact)
    return out


def _gather(rows: list[tuple[Any, np.ndarray, float, tuple[float, ...]]], n: int) -> tuple[np.ndarray, ...]:
    """The sample indices, τ, durations and per-phase values of ``rows`` as per-sample arrays."""
    idx = np.concatenate([np.arange(n)[sel] for sel, _, _, _ in rows])
    tau = np.concatenate([r[1] for r in rows])
    sizes = [r[1].size for r in rows]
    dur = np.concatenate([np.full(m, r[2]) for m, r in zip(sizes, rows)])
    values = tuple(np.concatenate([np.full(m, r[3][j]) for m, r in zip(sizes, rows)]) for j in range(len(rows[0][3])))
    return (idx, tau, dur) + values


def _fill_side(
    robot: RobotParams, rows: Mapping[str, list[tuple[Any, np.ndarray, float, tuple[float, ...]]]], n: int,
    arrays: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], angles: tuple[float, float, float],
) -> None:
    """Writes one foot's swing (eq. 4.5), toe / heel rotations (eq. 4.8) and flat stance into
    (pose, vel, acc, contact); ``angles`` = (θ_i, θ_e, swing height)."""
    pose, vel, acc, contact = arrays
    th_i, th_e, height = angles
    for kind in ("swing", "toe", "heel"):
        if not rows[kind]:
            continue
        g = _gather(rows[kind], n)
        idx, tau, dur = g[:3]
        if kind == "swing":
            ax, bx, az, bz, ap, bp = g[3:]
            v, d1, d2 = cycloid_blend(((ax, bx, 0.0), (az, bz, height), (ap, bp, 0.0)), tau, dur)  # type: ignore[arg-type]
            contact[idx] = CONTACT_SWING
        elif kind == "toe":
            v, d1, d2 = _rotation(robot, g[3], 0.0, th_i, "toe", tau, dur)  # type: ignore[arg-type]
            contact[idx] = CONTACT_TOE
        else:
            v, d1, d2 = _rotation(robot, g[3], th_e, 0.0, "heel", tau, dur)  # type: ignore[arg-type]
            contact[idx] = CONTACT_HEEL
        pose[idx, 0], pose[idx, 2], pose[idx, 3] = v
        vel[idx, 0], vel[idx, 2], vel[idx, 3] = d1
        acc[idx, 0], acc[idx, 2], acc[idx, 3] = d2
    if rows["flat"]:  # feet flat and still: x only (z, pitch and the rates stay 0)
        g = _gather(rows["flat"], n)
        pose[g[0], 0] = g[3]


def lowest_sole_height(robot: RobotParams, foot: FootTrajectory) -> np.ndarray:
    """Height of the lowest point of the sole (N,) [m]: min over the heel and toe edges."""
    return np.minimum(foot.height(robot.heel_offset), foot.height(robot.toe_offset))


def contact_edge_height(robot: RobotParams, foot: FootTrajectory) -> np.ndarray:
    """Height (N,) [m] of the edge the contact code says is on the ground (NaN in swing).

    Flat: the lower of heel and toe (both should be 0); heel / toe contact: that edge.
    """
    heel, toe = foot.height(robot.heel_offset), foot.height(robot.toe_offset)
    out = np.full(foot.t.size, np.nan)
    c = foot.contact
    out[c == CONTACT_FLAT] = np.maximum(np.abs(heel), np.abs(toe))[c == CONTACT_FLAT]
    out[c == CONTACT_HEEL] = heel[c == CONTACT_HEEL]
    out[c == CONTACT_TOE] = toe[c == CONTACT_TOE]
    return out


def feet_mass_points(robot: RobotParams, feet: Mapping[str, FootTrajectory]) -> dict[str, tuple[np.ndarray, ...]]:
    """The three-mass model's foot masses: the ankle point (0, a) of each sole frame (eq. 2.7)."""
    return {s: f.point(0.0, robot.ankle_height) for s, f in feet.items()}
