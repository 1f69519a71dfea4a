"""The sole trajectories of a footstep list with yaw (eq. 4.5 and 4.8 in each foot's own frame).

Swing: x and y of the sole frame follow the cycloid of eq. (4.5) from the lift-off pose to the
landing pose, the height the cycloid plus the lift, pitch and yaw the cycloid; the toe-off and
heel-strike rotations of eq. (4.8) turn about each foot's own (yawed) toe / heel edge.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from heeltoe_model.footstep import LEFT, RIGHT
from heeltoe_model.walk_params import PlanningError
from heeltoe_planner import swing
from heeltoe_planner.gait import Gait
from heeltoe_planner.swing import SWING_HEIGHT, FootTrajectory, _gather, cycloid_blend, edge_rotation, phase_samples
from heeltoe_planner.transition import TransitionSolution


@dataclass(frozen=True)
class YawedFootTrajectory(FootTrajectory):
    """A :class:`FootTrajectory` whose sole also yaws: ``yaw`` / ``yaw_vel`` / ``yaw_acc`` (N,)
    [rad, rad/s, rad/s²].  ``pose`` is (x, y, z, pitch) as before; pitch is about the foot's own
    (yawed) y axis, so a sole point (ξ, 0, ζ) is at ``p + Rz(ψ) (ξ cos φ + ζ sin φ, 0,
    -ξ sin φ + ζ cos φ)``."""

    yaw: np.ndarray = field(default_factory=lambda: np.zeros(0))
    yaw_vel: np.ndarray = field(default_factory=lambda: np.zeros(0))
    yaw_acc: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def point(self, xi: float, zeta: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration (N, 3) of the sole-frame point (ξ, 0, ζ) [m]."""
        x, y, z, ph = self.pose.T
        dx, dy, dz, dph = self.vel.T
        ddx, ddy, ddz, ddph = self.acc.T
        ps, dps, ddps = self.yaw, self.yaw_vel, self.yaw_acc
        c, s = np.cos(ph), np.sin(ph)
        os_, oz = xi * c + zeta * s, -xi * s + zeta * c  # along the foot, up
        dos, doz = oz * dph, -os_ * dph
        ddos = oz * ddph - os_ * dph * dph
        ddoz = -os_ * ddph - oz * dph * dph
        cy, sy = np.cos(ps), np.sin(ps)
        pos = np.stack([x + cy * os_, y + sy * os_, z + oz], axis=1)
        vel = np.stack([dx - sy * dps * os_ + cy * dos, dy + cy * dps * os_ + sy * dos, dz + doz], axis=1)
        acc = np.stack(
            [
                ddx - cy * dps * dps * os_ - sy * ddps * os_ - 2.0 * sy * dps * dos + cy * ddos,
                ddy - sy * dps * dps * os_ + cy * ddps * os_ + 2.0 * cy * dps * dos + sy * ddos,
                ddz + ddoz,
            ],
            axis=1,
        )
        return pos, vel, acc


def _fill_yawed(
    robot: Any, rows: Mapping[str, list[tuple[Any, np.ndarray, float, tuple[float, ...]]]], n: int,
    arrays: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], swing_height: float,
) -> None:
    """Writes one foot's swing, toe / heel rotations and resting phases into (P, V, A, contact)."""
    P, V, A, contact = arrays
    if rows["swing"]:
        idx, tau, dur, xa, xb, ya, yb, za, zb, pa, pb, ya_, yb_ = _gather(rows["swing"], n)
        ends = ((xa, xb, 0.0), (ya, yb, 0.0), (za, zb, swing_height), (pa, pb, 0.0), (ya_, yb_, 0.0))
        v, d1, d2 = cycloid_blend(ends, tau, dur)  # type: ignore[arg-type]
        P[idx, 0:5], V[idx, 0:5], A[idx, 0:5] = v.T, d1.T, d2.T
        contact[idx] = swing.CONTACT_SWING
    for about in ("toe", "heel"):
        if not rows[about]:
            continue
        idx, tau, dur, phi0, phi1, fx, fy, cy, sy, yaw = _gather(rows[about], n)
        (s, z, phi), (ds, dz, dphi), (dds, ddz, ddphi) = edge_rotation(robot, phi0, phi1, about, tau, dur)  # type: ignore[arg-type]
        contact[idx] = swing.CONTACT_TOE if about == "toe" else swing.CONTACT_HEEL
        P[idx, 0], P[idx, 1] = fx + cy * s, fy + sy * s  # along the foot's own x
        V[idx, 0], V[idx, 1], A[idx, 0], A[idx, 1] = cy * ds, sy * ds, cy * dds, sy * dds
        P[idx, 2], V[idx, 2], A[idx, 2] = z, dz, ddz
        P[idx, 3], V[idx, 3], A[idx, 3] = phi, dphi, ddphi
        P[idx, 4] = yaw
    if rows["flat"]:
        idx, _, _, fx, fy, yaw = _gather(rows["flat"], n)
        P[idx, 0], P[idx, 1], P[idx, 4] = fx, fy, yaw


def footstep_trajectories(
    gait: Gait, t: np.ndarray, rolling: Mapping[int, TransitionSolution], swing_height: float = SWING_HEIGHT
) -> dict[str, YawedFootTrajectory]:
    """Both feet's yawed sole trajectories at t (N,) (eq. 4.5, 4.8 in each foot's frame)."""
    if not (math.isfinite(swing_height) and swing_height >= 0.0):
        raise PlanningError(f"swing_height = {swing_height} m must be >= 0")
    robot = gait.robot
    toe, heel = robot.toe_offset, -robot.heel_offset
    t = np.asarray(t, dtype=float)
    n = t.size
    out: dict[str, YawedFootTrajectory] = {}
    samples = phase_samples(gait, t)
    for side in (LEFT, RIGHT):
        P = np.zeros((n, 6))  # x, y, z, pitch, yaw  (+ spare)
        V = np.zeros((n, 6))
        A = np.zeros((n, 6))
        contact = np.full(n, swing.CONTACT_FLAT, dtype=int)
        # per kind of phase, all its samples at once (per-sample ends: the same element operations)
        rows: dict[str, list[tuple[Any, np.ndarray, float, tuple[float, ...]]]] = {"swing": [], "toe": [], "heel": [], "flat": []}
        for k, ph, sel, dur, tau in samples:
            if ph.kind == "ss" and ph.swing == side:
                fa, fb = ph.swing_from, ph.swing_to
                assert fa is not None and fb is not None
                prev, nxt = rolling.get(k - 1), rolling.get(k + 1)
                pa = prev.theta_i if prev is not None else 0.0
                sa, za = (toe * (1.0 - math.cos(pa)), toe * math.sin(pa)) if prev is not None else (0.0, 0.0)
                pb = nxt.theta_e if nxt is not None else 0.0
                sb, zb = (-heel * (1.0 - math.cos(pb)), -heel * math.sin(pb)) if nxt is not None else (0.0, 0.0)
                xa, ya = fa.x + math.cos(fa.yaw) * sa, fa.y + math.sin(fa.yaw) * sa
                xb, yb = fb.x + math.cos(fb.yaw) * sb, fb.y + math.sin(fb.yaw) * sb
                rows["swing"].append((sel, tau, dur, (xa, xb, ya, yb, za, zb, pa, pb, fa.yaw, fb.yaw)))
            elif ph.kind == "ds" and k in rolling and ph.rear is not None and ph.front is not None and (
                ph.rear.side == side or ph.front.side == side
            ):
                sol = rolling[k]
                rear = ph.rear.side == side
                foot = ph.rear if rear else ph.front
                phi0, phi1 = (0.0, sol.theta_i) if rear else (sol.theta_e, 0.0)
                values = (phi0, phi1, foot.x, foot.y, math.cos(foot.yaw), math.sin(foot.yaw), foot.yaw)
                rows["toe" if rear else "heel"].append((sel, tau, dur, values))
            else:
                foot = ph.feet[side]
                rows["flat"].append((sel, tau, dur, (foot.x, foot.y, foot.yaw)))
        _fill_yawed(robot, rows, n, (P, V, A, contact), swing_height)
        out[side] = YawedFootTrajectory(
            side, t, P[:, :4].copy(), V[:, :4].copy(), A[:, :4].copy(), contact,
            yaw=P[:, 4].copy(), yaw_vel=V[:, 4].copy(), yaw_acc=A[:, 4].copy(),
        )
    return out
