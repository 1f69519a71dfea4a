r"""Footstep plans with yaw: turning in place, curved walks, side steps (issue #14, beyond the thesis).

The thesis plans one straight walk (eq. 3.1-3.3: every footstep at yaw 0, the feet at y = ±w/2)
and names turning as future work.  :func:`plan_footsteps` plans the walk for an explicit list
of footsteps (x, y, yaw and side each, in ``odom``) with the same pipeline as
:func:`heeltoe_planner.plan.make_plan` -- gait, reference ZMP, transitions, feet, three-mass
trunk, IK, joint velocities -- with every x-aligned step generalised to the foot's own frame:

* **Gait** (section 2.3): the same timeline (start, SS_k / DS_k per footstep, end), the footsteps
  taken from the list; :func:`check_footsteps` refuses, with the reason, what the legs can't do
  (yaw between the feet beyond ``max_step_yaw``, feet that would cross or collide at landing or
  during the swing, steps longer than ``step_length`` or wider than ``step_width +
  max_lateral_step``).
* **Support polygons** (eq. 3.4-3.13): :mod:`heeltoe_planner.support_polygon` builds them from
  :meth:`Footstep.corners` / ``toe_edge`` / ``heel_edge``, which are already in the foot's
  (yawed) frame; a DS without heel-toe roll is marked ``last_step`` (the rear foot stays flat:
  hull of the rear sole and the front heel edge, like the thesis' closing step).
* **Reference ZMP** (eq. 3.14's via points in each foot's frame): in SS the ZMP rolls from the
  support foot's heel to its toe (or to its centre if the next DS does not roll) on a line
  ``ZMP_INSET`` inside the foot's inner edge; in DS it crosses from the rear foot's last via
  point to the front foot's heel.  Every segment is the half-cosine of eq. (3.15)-(3.17) with
  zero end slopes (``ẋ_a = 0``), applied to the 2-D point, so the ZMP is C¹ and, the via points
  lying in the convex polygons, inside them.  The thesis' lateral quadratic / cosine pair
  (eq. 3.18-3.21) assumes parallel feet at ±w/2 and is not used here.
* **Transitions** (eq. 4.1-4.2): solved per DS for the forward distance between the two sole
  frames (in the mean heading of the feet); a DS rolls (toe-off behind, heel strike in front)
  when that distance is at least ``MIN_HEEL_TOE_STEP`` and ``heel_toe`` is on, else both feet
  stay flat.  The rotations of eq. (4.8) act about each foot's own (yawed) toe / heel edge.
* **Swing** (eq. 4.5): x and y of the sole frame follow the cycloid from the lift-off pose to the
  landing pose, the height the cycloid plus the lift, pitch AND yaw the cycloid.
* **Trunk** (eq. 4.3-4.7): the BVP of :func:`heeltoe_planner.three_mass.solve_trunk` on the
  yawed feet's masses; its yaw is the mean of the two feet's yaws (so each hip yaw joint takes
  half of the angle between the feet).
* **IK** (6.4): the sole targets relative to the yawed trunk, ``R = Rz(ψ_f - ψ_b) Ry(φ)``,
  ``p = Rz(-ψ_b) (p_f - p_b)``; joint velocities (6.12)-(6.13) from the relative twist.

Zero yaw is not routed through here: :func:`make_plan` keeps today's arithmetic for the table
7.1 walk.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from heeltoe_msgs_py.contract import SIDES
from heeltoe_msgs_py.robot import RobotParams
from heeltoe_planner.gait import BOTH, LEFT, RIGHT, Footstep, Gait, Phase
from heeltoe_planner.params import InfeasibleGaitError, PlanningError, WalkParams
from heeltoe_planner.plan import MAX_FOOT_PITCH, TRUNK_THREE_MASS, TRUNK_WHOLE_BODY
from heeltoe_planner.plan_summary import margin_summary, sole_summary, summary_head, zmp_error_summary
from heeltoe_planner.swing import (
    CONTACT_FLAT,
    CONTACT_HEEL,
    CONTACT_SWING,
    CONTACT_TOE,
    SWING_HEIGHT,
    FootTrajectory,
    bump,
    cycloid,
    phase_selections,
    quintic,
)
from heeltoe_planner.transition import TransitionSolution, solve_transitions

MIN_HEEL_TOE_STEP = 0.3  # [m] shortest forward step that rolls heel-toe (verified gait range 0.3-0.6 m)
FOOT_CLEARANCE = 0.01  # [m] smallest gap between the two soles (landing and swing)
ZMP_INSET = 0.03  # [m] via points this far inside the foot's inner edge (eq. 3.14's m)
SWING_CHECK_SAMPLES = 11  # swing poses checked for a collision with the stance foot


def _sigma(side: str) -> float:
    return 1.0 if side == LEFT else -1.0


def stand_feet(params: WalkParams) -> dict[str, Footstep]:
    """The stand pose's footsteps: both feet at x = 0, y = ±w/2, yaw 0 (eq. 3.3)."""
    return {LEFT: Footstep(0.0, 0.5 * params.step_width, 0.0, LEFT), RIGHT: Footstep(0.0, -0.5 * params.step_width, 0.0, RIGHT)}


def relative_pose(a: Footstep, b: Footstep) -> tuple[float, float, float]:
    """(forward, lateral, yaw) of footstep ``b`` in the sole frame of ``a`` [m, m, rad]."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    dx, dy = b.x - a.x, b.y - a.y
    return c * dx + s * dy, -s * dx + c * dy, b.yaw - a.yaw


def _separated(p: np.ndarray, q: np.ndarray, gap: float) -> bool:
    """True if the convex polygons p, q (K, 2) are at least ``gap`` apart along some edge normal."""
    for poly in (p, q):
        e = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack((e[:, 1], -e[:, 0]))
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        for n in normals:
            a, b = p @ n, q @ n
            if a.min() - b.max() >= gap or b.min() - a.max() >= gap:
                return True
    return False


def _separated_swing(
    stance: np.ndarray, a: Footstep, b: Footstep, taus: np.ndarray, robot: RobotParams, gap: float
) -> np.ndarray:
    """:func:`_separated` of the stance sole (K, 2) and the swing sole at each ``taus`` (J,) of
    the swing from ``a`` to ``b`` (:func:`_swing_pose`), all at once: (J,) bool."""
    c = cycloid(np.asarray(taus, dtype=float))[0]
    x, y, yaw = a.x + (b.x - a.x) * c, a.y + (b.y - a.y) * c, a.yaw + (b.yaw - a.yaw) * c
    h, t, hw = robot.heel_offset, robot.toe_offset, 0.5 * robot.foot_width
    local = np.array([[h, -hw], [t, -hw], [t, hw], [h, hw]])
    cy, sy = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    swing = np.stack([x[:, None] + cy * local[:, 0] - sy * local[:, 1], y[:, None] + sy * local[:, 0] + cy * local[:, 1]], axis=2)
    polys = np.concatenate([np.broadcast_to(stance, swing.shape), swing], axis=1)  # (J, 2K, 2): edges of both
    k = stance.shape[0]
    ea, eb = polys[:, :k], polys[:, k:]
    e = np.concatenate([np.roll(ea, -1, axis=1) - ea, np.roll(eb, -1, axis=1) - eb], axis=1)
    normals = np.stack([e[..., 1], -e[..., 0]], axis=2)
    normals /= np.linalg.norm(normals, axis=2)[..., None]
    pa = np.einsum("kd,jnd->jkn", stance, normals)  # (J, K, 2K): stance corners on every normal
    pb = np.einsum("jkd,jnd->jkn", swing, normals)
    gap_ab = pa.min(axis=1) - pb.max(axis=1)
    gap_ba = pb.min(axis=1) - pa.max(axis=1)
    return np.any((gap_ab >= gap) | (gap_ba >= gap), axis=1)


def _swing_pose(a: Footstep, b: Footstep, tau: float) -> Footstep:
    c = float(cycloid(np.array([tau]))[0][0])
    return Footstep(a.x + (b.x - a.x) * c, a.y + (b.y - a.y) * c, a.yaw + (b.yaw - a.yaw) * c, a.side)


def check_footsteps(
    steps: Sequence[Footstep], start: Mapping[str, Footstep], params: WalkParams, robot: RobotParams
) -> None:
    """Refuse (:class:`InfeasibleGaitError` naming the step, the value and the limit) a footstep
    list the legs can't walk: non-finite values, unknown sides, the same foot twice in a row,
    yaw between the feet beyond ``max_step_yaw``, a step forward or backward longer than
    ``step_length``, a stance wider than ``step_width + max_lateral_step``, feet that cross
    (the left foot right of the right one) or come closer than ``FOOT_CLEARANCE`` at landing or
    at any of ``SWING_CHECK_SAMPLES`` poses of the swing (the soles' rectangles in odom).
    Yaws are taken as given, not wrapped: a list must keep them continuous (a foot turning from
    3.1 to -3.1 rad would swing through 6.2 rad and is refused)."""
    cur = dict(start)
    for side in (LEFT, RIGHT):
        if side not in cur or cur[side].side != side:
            raise PlanningError(f"start must give the {side} footstep with side {side!r}")
    prev: str | None = None
    max_width = params.step_width + params.max_lateral_step
    for k, f in enumerate(steps, start=1):
        if not isinstance(f, Footstep):
            raise PlanningError(f"step {k}: {f!r} is not a Footstep")
        if f.side not in (LEFT, RIGHT):
            raise PlanningError(f"step {k}: side = {f.side!r} must be 'l_' or 'r_'")
        if not all(math.isfinite(v) for v in (f.x, f.y, f.yaw)):
            raise PlanningError(f"step {k}: footstep {f} must be finite")
        if f.side == prev:
            raise InfeasibleGaitError(f"step {k}: the {f.side} foot steps twice in a row (the feet must alternate)")
        prev = f.side
        other = RIGHT if f.side == LEFT else LEFT
        stance = cur[other]
        fwd, lat, dyaw = relative_pose(stance, f)
        sg = _sigma(f.side)
        if abs(dyaw) > params.max_step_yaw + 1e-12:
            raise InfeasibleGaitError(
                f"step {k}: yaw between the feet {dyaw:.4f} rad exceeds max_step_yaw = {params.max_step_yaw} rad "
                f"(hip yaw range: each leg takes half; yaws must be continuous, not wrapped)"
            )
        if abs(fwd) > params.step_length + 1e-9:
            raise InfeasibleGaitError(
                f"step {k}: the {f.side} foot lands {fwd:.4f} m {'ahead of' if fwd > 0 else 'behind'} the stance foot; "
                f"step_length = {params.step_length} m is the longest step (out of reach)"
            )
        if sg * lat <= 0.0:
            raise InfeasibleGaitError(
                f"step {k}: the {f.side} foot would cross the stance foot (lateral {lat:.4f} m in its frame)"
            )
        if sg * lat > max_width + 1e-9:
            raise InfeasibleGaitError(
                f"step {k}: stance width {sg * lat:.4f} m exceeds step_width + max_lateral_step = {max_width:.4f} m "
                "(out of reach)"
            )
        poly_stance = stance.corners(robot)
        taus = np.linspace(0.0, 1.0, SWING_CHECK_SAMPLES)[1:]
        sep = _separated_swing(poly_stance, cur[f.side], f, taus, robot, FOOT_CLEARANCE)
        if not np.all(sep):
            tau = float(taus[int(np.argmin(sep))])
            raise InfeasibleGaitError(
                f"step {k}: the {f.side} foot would collide with the stance foot "
                f"({'at landing' if tau == 1.0 else f'during the swing, τ = {tau:.1f}'}; soles closer than "
                f"{FOOT_CLEARANCE} m)"
            )
        cur[f.side] = f


def footstep_gait(
    steps: Sequence[Footstep],
    params: WalkParams,
    robot: RobotParams,
    start: Mapping[str, Footstep] | None = None,
    *,
    checked_from: int = 0,
) -> Gait:
    """Phase timeline (section 2.3) of a footstep list: start, SS_k / DS_k per step, end.

    ``last_step`` marks the final SS / DS (the closing step, like :func:`plan_gait`).  The
    Gait's ``params`` are the caller's (its ``n_steps`` is not used; ``len(steps)`` is).
    ``checked_from``: the first ``checked_from`` steps are already walked (a continuation,
    :mod:`heeltoe_planner.continuation`) and are not checked against ``params`` again."""
    start = stand_feet(params) if start is None else dict(start)
    cur0 = dict(start)
    for f in list(steps)[:checked_from]:
        cur0[f.side] = f
    check_footsteps(list(steps)[checked_from:], cur0, params, robot)
    if not steps:
        raise PlanningError("a footstep plan needs at least one step")
    t_s, t_ss = params.step_time, params.t_ss
    footsteps: dict[str, list[Footstep]] = {s: [start[s]] for s in (LEFT, RIGHT)}
    phases: list[Phase] = []
    bounds = [0.0]

    def add(**kw: Any) -> Phase:
        ph = Phase(index=len(phases), **kw)
        phases.append(ph)
        bounds.append(ph.t1)
        return ph

    n = len(steps)
    cur = {s: start[s] for s in (LEFT, RIGHT)}
    add(kind="start", t0=0.0, t1=params.start_time, support=BOTH, swing=None, step_index=0, feet=dict(cur))
    for k, new in enumerate(steps, start=1):
        swing = new.side
        support = RIGHT if swing == LEFT else LEFT
        t_k = params.start_time + (k - 1) * t_s
        footsteps[swing].append(new)
        ss = add(
            kind="ss", t0=t_k, t1=t_k + t_ss, support=support, swing=swing, step_index=k,
            feet=dict(cur), swing_from=cur[swing], swing_to=new, last_step=(k == n),
        )
        rear = cur[support]
        cur = dict(cur)
        cur[swing] = new
        add(
            kind="ds", t0=ss.t1, t1=params.start_time + k * t_s, support=BOTH, swing=None, step_index=k,
            feet=dict(cur), rear=rear, front=new, last_step=(k == n),
        )
    t_end0 = params.start_time + n * t_s
    add(kind="end", t0=t_end0, t1=t_end0 + params.end_time, support=BOTH, swing=None, step_index=n + 1, feet=dict(cur))
    return Gait(params=params, robot=robot, footsteps=footsteps, phases=phases, boundaries=np.array(bounds))


def forward_distance(rear: Footstep, front: Footstep) -> float:
    """Distance of the front sole frame ahead of the rear one along the feet's mean heading [m]."""
    psi = 0.5 * (rear.yaw + front.yaw)
    return math.cos(psi) * (front.x - rear.x) + math.sin(psi) * (front.y - rear.y)


def rolling_transitions(
    gait: Gait, robot: RobotParams, heel_toe: bool, max_foot_pitch: float | None
) -> dict[int, TransitionSolution]:
    """Phase index -> eq. (4.1)-(4.2) solution for every DS that rolls heel-toe (see module doc)."""
    out: dict[int, TransitionSolution] = {}
    if not heel_toe:
        return out
    cache: dict[float, TransitionSolution | None] = {}
    for ph in gait.phases:
        if ph.kind != "ds" or ph.last_step:
            continue
        assert ph.rear is not None and ph.front is not None
        d = forward_distance(ph.rear, ph.front)
        if d < MIN_HEEL_TOE_STEP:
            continue
        key = round(d, 12)
        if key not in cache:
            try:
                cache[key] = solve_transitions(robot, d, gait.params.trunk_height, max_foot_pitch)
            except InfeasibleGaitError:
                cache[key] = None
        sol = cache[key]
        if sol is not None:
            out[ph.index] = sol
    return out


def mark_flat_ds(gait: Gait, rolling: Mapping[int, TransitionSolution]) -> Gait:
    """The gait with every DS that does not roll marked ``last_step`` (rear foot flat: its polygon
    is the hull of the rear sole and the front heel edge, :func:`support_polygon.phase_polygon`)."""
    from dataclasses import replace

    phases = [
        replace(ph, last_step=True) if ph.kind == "ds" and ph.index not in rolling else ph for ph in gait.phases
    ]
    return Gait(params=gait.params, robot=gait.robot, footsteps=gait.footsteps, phases=phases, boundaries=gait.boundaries)


# ---- reference ZMP -----------------------------------------------------------------------------
def via_point(foot: Footstep, robot: RobotParams, where: str, inset: float = ZMP_INSET) -> np.ndarray:
    """Eq. (3.14)'s via point on ``foot`` in odom (2,): at its heel edge, toe edge or under the
    ankle ('heel' | 'toe' | 'centre'), ``inset`` inside the inner edge (toward the other foot)."""
    xi = {"heel": robot.heel_offset, "toe": robot.toe_offset, "centre": 0.0}[where]
    lat = -_sigma(foot.side) * (0.5 * robot.foot_width - inset)
    return foot.to_world(np.array([[xi, lat]]))[0]


@dataclass(frozen=True, eq=False)
class FootstepZmp:
    """Piecewise half-cosine reference ZMP (eq. 3.15-3.17 with ẋ_a = 0, in 2-D) of a footstep gait.

    ends (P, 2, 2): per phase its start and end point [m]; evaluate / derivative /
    second_derivative like :class:`heeltoe_planner.zmp_interpolation.ZmpTrajectory`."""

    gait: Gait
    ends: np.ndarray
    corrected_segments: tuple[int, ...] = ()

    def _eval(self, t: np.ndarray | float, order: int) -> np.ndarray:
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        idx = np.atleast_1d(np.asarray(self.gait.phase_index(t_arr)))
        t0, t1 = self.gait.boundaries[idx], self.gait.boundaries[idx + 1]
        T = t1 - t0
        w = math.pi / T
        arg = np.clip(t_arr - t0, 0.0, T) * w
        a, b = self.ends[idx, 0], self.ends[idx, 1]
        if order == 0:
            f = 0.5 * (1.0 - np.cos(arg))
        elif order == 1:
            f = 0.5 * w * np.sin(arg)
        else:
            f = 0.5 * w * w * np.cos(arg)
        out: np.ndarray = (a if order == 0 else 0.0) + (b - a) * f[:, None]
        return out

    def evaluate(self, t: np.ndarray | float) -> np.ndarray:
        return self._eval(t, 0)

    def derivative(self, t: np.ndarray | float) -> np.ndarray:
        return self._eval(t, 1)

    def second_derivative(self, t: np.ndarray | float) -> np.ndarray:
        return self._eval(t, 2)


def footstep_zmp(gait: Gait, rolling: Mapping[int, TransitionSolution]) -> FootstepZmp:
    """The reference ZMP of a footstep gait (module docstring)."""
    robot = gait.robot
    phases = gait.phases
    ends = np.zeros((len(phases), 2, 2))
    first, last = phases[0].feet, phases[-1].feet
    mid0 = 0.5 * np.array([first[LEFT].x + first[RIGHT].x, first[LEFT].y + first[RIGHT].y])
    mid1 = 0.5 * np.array([last[LEFT].x + last[RIGHT].x, last[LEFT].y + last[RIGHT].y])
    # SS via points first
    ss_pts: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for ph in phases:
        if ph.kind != "ss":
            continue
        foot = ph.support_foot
        assert foot is not None
        nxt = ph.index + 1
        p1 = via_point(foot, robot, "toe" if nxt in rolling else "centre")
        ss_pts[ph.index] = (via_point(foot, robot, "heel"), p1)
    for ph in phases:
        i = ph.index
        if ph.kind == "start":
            ends[i] = (mid0, ss_pts[i + 1][0])
        elif ph.kind == "ss":
            ends[i] = ss_pts[i]
        elif ph.kind == "ds":
            assert ph.front is not None
            b = ss_pts[i + 1][0] if i + 1 in ss_pts else via_point(ph.front, robot, "heel")
            ends[i] = (ss_pts[i - 1][1], b)
        else:
            ends[i] = (ends[i - 1, 1], mid1)
    return FootstepZmp(gait, ends)


# ---- feet --------------------------------------------------------------------------------------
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


def _along(foot: Footstep, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return foot.x + math.cos(foot.yaw) * s, foot.y + math.sin(foot.yaw) * s


def footstep_trajectories(
    gait: Gait, t: np.ndarray, rolling: Mapping[int, TransitionSolution], swing_height: float = SWING_HEIGHT
) -> dict[str, YawedFootTrajectory]:
    """Both feet's yawed sole trajectories at t (N,) (eq. 4.5, 4.8 in each foot's frame)."""
    if not (math.isfinite(swing_height) and swing_height >= 0.0):
        raise PlanningError(f"swing_height = {swing_height} m must be >= 0")
    robot = gait.robot
    toe, heel = robot.toe_offset, -robot.heel_offset
    t = np.asarray(t, dtype=float)
    idx = np.atleast_1d(gait.phase_index(t))
    n = t.size
    out: dict[str, YawedFootTrajectory] = {}
    selections = phase_selections(idx, len(gait.phases))
    for side in (LEFT, RIGHT):
        P = np.zeros((n, 6))  # x, y, z, pitch, yaw  (+ spare)
        V = np.zeros((n, 6))
        A = np.zeros((n, 6))
        contact = np.full(n, CONTACT_FLAT, dtype=int)
        for k, ph in enumerate(gait.phases):
            sel = selections[k]
            if sel is None:
                continue
            dur = ph.t1 - ph.t0
            tau = np.clip((t[sel] - ph.t0) / dur, 0.0, 1.0)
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
                c, dc, ddc = cycloid(tau)
                bb, db, ddb = bump(tau)
                ends = ((xa, xb, 0.0), (ya, yb, 0.0), (za, zb, swing_height), (pa, pb, 0.0), (fa.yaw, fb.yaw, 0.0))
                for j, (v0, v1, lift) in enumerate(ends):
                    P[sel, j] = v0 + (v1 - v0) * c + lift * bb
                    V[sel, j] = ((v1 - v0) * dc + lift * db) / dur
                    A[sel, j] = ((v1 - v0) * ddc + lift * ddb) / (dur * dur)
                contact[sel] = CONTACT_SWING
            elif ph.kind == "ds" and k in rolling and ph.rear is not None and ph.front is not None and (
                ph.rear.side == side or ph.front.side == side
            ):
                sol = rolling[k]
                rear = ph.rear.side == side
                foot = ph.rear if rear else ph.front
                phi0, phi1 = (0.0, sol.theta_i) if rear else (sol.theta_e, 0.0)
                q, dq, ddq = quintic(tau)
                phi = phi0 + (phi1 - phi0) * q
                dphi = (phi1 - phi0) * dq / dur
                ddphi = (phi1 - phi0) * ddq / (dur * dur)
                cp, sp = np.cos(phi), np.sin(phi)
                if rear:  # about the toe edge: s = t (1 - cos φ), z = t sin φ
                    s, ds, dds = toe * (1.0 - cp), toe * sp * dphi, toe * (cp * dphi**2 + sp * ddphi)
                    z, dz, ddz = toe * sp, toe * cp * dphi, toe * (-sp * dphi**2 + cp * ddphi)
                    contact[sel] = CONTACT_TOE
                else:  # about the heel edge: s = -e (1 - cos φ), z = -e sin φ
                    s, ds, dds = -heel * (1.0 - cp), -heel * sp * dphi, -heel * (cp * dphi**2 + sp * ddphi)
                    z, dz, ddz = -heel * sp, -heel * cp * dphi, -heel * (-sp * dphi**2 + cp * ddphi)
                    contact[sel] = CONTACT_HEEL
                cy, sy = math.cos(foot.yaw), math.sin(foot.yaw)
                P[sel, 0], P[sel, 1] = _along(foot, s)
                V[sel, 0], V[sel, 1], A[sel, 0], A[sel, 1] = cy * ds, sy * ds, cy * dds, sy * dds
                P[sel, 2], V[sel, 2], A[sel, 2] = z, dz, ddz
                P[sel, 3], V[sel, 3], A[sel, 3] = phi, dphi, ddphi
                P[sel, 4] = foot.yaw
            else:
                foot = ph.feet[side]
                P[sel, 0], P[sel, 1], P[sel, 4] = foot.x, foot.y, foot.yaw
        out[side] = YawedFootTrajectory(
            side, t, P[:, :4].copy(), V[:, :4].copy(), A[:, :4].copy(), contact,
            yaw=P[:, 4].copy(), yaw_vel=V[:, 4].copy(), yaw_acc=A[:, 4].copy(),
        )
    return out


# ---- trunk orientation and IK targets -----------------------------------------------------------
def yaw_quaternions(yaw: np.ndarray) -> np.ndarray:
    """(x, y, z, w) quaternions (N, 4) of rotations by ``yaw`` about +z."""
    h = 0.5 * np.asarray(yaw, dtype=float)
    return np.column_stack([np.zeros(h.size), np.zeros(h.size), np.sin(h), np.cos(h)])


def sole_targets(foot: YawedFootTrajectory, base_pos: np.ndarray, base_yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R (N,3,3), p (N,3)) of a yawed sole relative to the yawed upright trunk (6.4 targets)."""
    n = base_pos.shape[0]
    rel = foot.yaw - base_yaw
    cz, sz = np.cos(rel), np.sin(rel)
    cp, sp = np.cos(foot.pose[:, 3]), np.sin(foot.pose[:, 3])
    R = np.zeros((n, 3, 3))  # Rz(rel) Ry(φ)
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = cz * cp, -sz, cz * sp
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = sz * cp, cz, sz * sp
    R[:, 2, 0], R[:, 2, 2] = -sp, cp
    d = foot.pose[:, :3] - base_pos
    cb, sb = np.cos(base_yaw), np.sin(base_yaw)
    p = np.column_stack([cb * d[:, 0] + sb * d[:, 1], -sb * d[:, 0] + cb * d[:, 1], d[:, 2]])
    return R, p


def relative_twist(
    foot: YawedFootTrajectory, base_pos: np.ndarray, base_vel: np.ndarray, base_yaw: np.ndarray, base_yaw_rate: np.ndarray
) -> np.ndarray:
    """[v; ω] (N, 6) of the sole relative to the yawed trunk, in base_link axes (eq. 6.12's ẋ)."""
    d = foot.pose[:, :3] - base_pos
    v = foot.vel[:, :3] - base_vel
    v = v - np.column_stack([-base_yaw_rate * d[:, 1], base_yaw_rate * d[:, 0], np.zeros(d.shape[0])])  # - ω_b × d
    cb, sb = np.cos(base_yaw), np.sin(base_yaw)
    rel = foot.yaw - base_yaw
    out = np.zeros((d.shape[0], 6))
    out[:, 0], out[:, 1], out[:, 2] = cb * v[:, 0] + sb * v[:, 1], -sb * v[:, 0] + cb * v[:, 1], v[:, 2]
    dph = foot.vel[:, 3]
    out[:, 3], out[:, 4] = -np.sin(rel) * dph, np.cos(rel) * dph  # φ̇ Rz(ψ_f - ψ_b) e_y
    out[:, 5] = foot.yaw_vel - base_yaw_rate
    return out


def _ik_yawed(
    ik_solver: Any,
    feet: Mapping[str, YawedFootTrajectory],
    base_pos: np.ndarray,
    base_yaw: np.ndarray,
    rotations: dict[str, np.ndarray] | None = None,
) -> np.ndarray:
    """IK of both legs for the yawed trunk; ``rotations``: the sole orientations of
    :func:`sole_targets` per side, filled on the first call and reused (they depend on the feet
    and the trunk's yaw only, which the whole-body correction does not change)."""
    q = np.zeros((base_pos.shape[0], 12))
    for j, side in enumerate(SIDES):
        if rotations is not None and side in rotations:
            # sole_targets' position with the kept rotations (the same arithmetic)
            R, cb, sb = rotations[side], rotations["cos_yaw"], rotations["sin_yaw"]
            d = feet[side].pose[:, :3] - base_pos
            p_rel = np.column_stack([cb * d[:, 0] + sb * d[:, 1], -sb * d[:, 0] + cb * d[:, 1], d[:, 2]])
        else:
            R, p_rel = sole_targets(feet[side], base_pos, base_yaw)
            if rotations is not None:
                rotations[side] = R
                rotations["cos_yaw"], rotations["sin_yaw"] = np.cos(base_yaw), np.sin(base_yaw)
        q[:, 6 * j : 6 * j + 6] = ik_solver.solve_many(side, R, p_rel)
    return q


def whole_body_correction_yawed(
    t: np.ndarray,
    base_pos: np.ndarray,
    base_yaw: np.ndarray,
    feet: Mapping[str, YawedFootTrajectory],
    zmp_target: np.ndarray,
    kin: Any,
    iterations: int,
) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """:func:`heeltoe_planner.plan.whole_body_correction` with the yawed trunk and feet: shift
    the trunk so the multi-body ZMP of the joint motion (Pinocchio, the URDF's masses) tracks the
    reference (the same cart-table BVP per pass).  Returns (base_pos, whole-body ZMP, RMS error
    per pass)."""
    from heeltoe_planner.inverse_kinematics import AnalyticLegIK
    from heeltoe_planner.plan import WHOLE_BODY_SENSITIVITY
    from heeltoe_planner.three_mass import solve_trunk

    sat = AnalyticLegIK(kin.robot, saturate=True)
    pos = np.array(base_pos, dtype=float)
    quat = yaw_quaternions(base_yaw)
    rotations: dict[str, np.ndarray] = {}
    q = _ik_yawed(sat, feet, pos, base_yaw, rotations)
    z_c = float(kin.com(pos[0], quat[0], q[0])[2])
    wb = kin.whole_body_zmp(t, pos, quat, q)
    history: list[float] = []
    for _ in range(max(0, int(iterations))):
        e = wb - zmp_target
        history.append(float(np.sqrt(np.mean(np.sum(e * e, axis=1)))))
        rhs = -e / WHOLE_BODY_SENSITIVITY
        pos[:, :2] += solve_trunk(t, rhs, (), 1.0, z_c, tuple(rhs[0]), tuple(rhs[-1])).pos[:, :2]
        q = _ik_yawed(sat, feet, pos, base_yaw, rotations)
        wb = kin.whole_body_zmp(t, pos, quat, q)
    e = wb - zmp_target
    history.append(float(np.sqrt(np.mean(np.sum(e * e, axis=1)))))
    return pos, wb, history


def plan_footsteps(
    steps: Sequence[Footstep],
    params: WalkParams,
    robot: RobotParams,
    *,
    start: Mapping[str, Footstep] | None = None,
    swing_height: float = SWING_HEIGHT,
    max_foot_pitch: float | None = MAX_FOOT_PITCH,
    kinematics: Any = None,
    ik: Any = None,
    whole_body_iterations: int = 0,
) -> Any:
    """Plan the walk over an explicit footstep list (module docstring); returns a
    :class:`heeltoe_planner.plan.Plan` (``feet`` are :class:`YawedFootTrajectory`, ``trunk_quat``
    yaws, ``zmp_traj`` a :class:`FootstepZmp`).  ``start``: the feet at t = 0 (default the stand
    pose); ``steps``: the footsteps in the order they are taken (the feet alternate); the
    timing (start, step, DSR, end), trunk height, heel-toe, IK method and the limits come from
    ``params``.  ``whole_body_iterations``: passes of :func:`whole_body_correction_yawed`
    (0: the three-mass trunk as it is).  Raises :class:`PlanningError` / :class:`InfeasibleGaitError` with the reason."""
    from heeltoe_planner.inverse_kinematics import IKError, make_ik
    from heeltoe_planner.kinematics import RobotKinematics
    from heeltoe_planner.plan import Plan, _check_height, _joint_velocities
    from heeltoe_planner.support_polygon import signed_distances
    from heeltoe_planner.three_mass import PointMass, multi_mass_zmp, solve_trunk

    if not isinstance(params, WalkParams):
        raise PlanningError(f"params must be a WalkParams, got {type(params).__name__}")
    tic = time.perf_counter()
    max_pitch = max_foot_pitch
    _check_height(params, robot)
    gait = footstep_gait(list(steps), params, robot, start)
    rolling = rolling_transitions(gait, robot, params.heel_toe, max_pitch)
    gait = mark_flat_ds(gait, rolling)
    t = gait.sample_times()
    zmp_traj = footstep_zmp(gait, rolling)
    zmp_ref = zmp_traj.evaluate(t)
    feet = footstep_trajectories(gait, t, rolling, swing_height)
    masses = {}
    for side, f in feet.items():
        pos, _, acc = f.point(0.0, robot.ankle_height)
        masses[side] = PointMass(robot.leg_mass, pos, acc)
    first, last = gait.phases[0].feet, gait.phases[-1].feet
    start_xy = (0.5 * (first[LEFT].x + first[RIGHT].x), 0.5 * (first[LEFT].y + first[RIGHT].y))
    end_xy = (0.5 * (last[LEFT].x + last[RIGHT].x), 0.5 * (last[LEFT].y + last[RIGHT].y))
    h = params.trunk_height
    trunk = solve_trunk(
        t, zmp_ref, [masses[LEFT], masses[RIGHT]], robot.trunk_mass, h, start_xy, end_xy,
        start_time=params.start_time, end_time=params.end_time,
    )
    zmp3 = multi_mass_zmp([masses[LEFT], PointMass(robot.trunk_mass, trunk.pos, trunk.acc), masses[RIGHT]])
    base_yaw = 0.5 * (feet[LEFT].yaw + feet[RIGHT].yaw)
    base_yaw_rate = 0.5 * (feet[LEFT].yaw_vel + feet[RIGHT].yaw_vel)
    base_pos, base_vel, base_acc = trunk.pos, trunk.vel, trunk.acc
    n = t.size
    ik_solver = ik if ik is not None else make_ik(params.ik_method, robot)
    kin = kinematics if kinematics is not None else RobotKinematics(robot)
    wb_zmp: np.ndarray | None = None
    wb_history: list[float] = []
    if whole_body_iterations > 0:
        from heeltoe_planner.three_mass import first_difference, second_difference

        base_pos, wb_zmp, wb_history = whole_body_correction_yawed(
            t, trunk.pos, base_yaw, feet, trunk.zmp, kin, whole_body_iterations
        )
        base_vel = np.column_stack([first_difference(t, base_pos[:, :2]), np.zeros(n)])
        base_acc = np.column_stack([second_difference(t, base_pos[:, :2]), np.zeros(n)])
    q = np.zeros((n, 12))
    dq = np.zeros((n, 12))
    for j, side in enumerate(SIDES):
        R, p_rel = sole_targets(feet[side], base_pos, base_yaw)
        try:
            q[:, 6 * j : 6 * j + 6] = ik_solver.solve_many(side, R, p_rel)
        except IKError as err:
            raise InfeasibleGaitError(f"inverse kinematics (6.4) fails for the {side} leg of the footstep plan: {err}") from err
        twist = relative_twist(feet[side], base_pos, base_vel, base_yaw, base_yaw_rate)
        dq[:, 6 * j : 6 * j + 6] = _joint_velocities(kin, side, q[:, 6 * j : 6 * j + 6], twist)
    mode = "thesis" if params.heel_toe else "hull"
    margin = signed_distances(gait, t, trunk.zmp, mode=mode)
    sol0 = next(iter(rolling.values()), None)
    summary: dict[str, Any] = {
        **summary_head(params, t, n),
        "footsteps": len(steps),
        "rolling_steps": len(rolling),
        **margin_summary(t, margin),
        **zmp_error_summary(zmp3, trunk.zmp, trunk.correction),
        **sole_summary(robot, feet),
        "max_joint_speed_rad_s": float(np.max(np.abs(dq))),
        "max_hip_yaw_rad": float(np.max(np.abs(q[:, [0, 6]]))),
        "max_trunk_acc_m_s2": float(np.max(np.linalg.norm(base_acc, axis=1))),
        "max_transition_residual_m": max((s.max_residual for s in rolling.values()), default=0.0),
    }
    summary["trunk_model"] = TRUNK_WHOLE_BODY if wb_history else TRUNK_THREE_MASS  # as make_plan's
    if wb_history:
        summary["three_mass_whole_body_zmp_error_rms_m"] = wb_history[0]
        summary["whole_body_correction_rms_m"] = wb_history
    summary["planning_time_ms"] = 1e3 * (time.perf_counter() - tic)
    summary["timing_ms"] = {}
    return Plan(
        params=params, robot=robot, gait=gait, zmp_traj=zmp_traj, t=t, zmp=trunk.zmp, zmp_interpolated=zmp_ref,
        trunk_pos=base_pos, trunk_vel=base_vel, trunk_acc=base_acc, trunk_quat=yaw_quaternions(base_yaw),
        sole={s: f.pose for s, f in feet.items()}, sole_vel={s: f.vel for s, f in feet.items()},
        contact={s: f.contact for s, f in feet.items()}, q=q, dq=dq, transition=sol0, corrected_segments=(),
        three_mass_zmp=zmp3, feet=feet, trunk=trunk, summary=summary, trunk_pos_three_mass=trunk.pos,
        whole_body_zmp=wb_zmp,
    )


def straight_footsteps(params: WalkParams) -> list[Footstep]:
    """The footsteps of the table 7.1 walk (eq. 3.1-3.3) as a list (right foot first)."""
    n, l_step, w = int(params.n_steps), params.step_length, params.step_width
    out = []
    for k in range(1, n + 1):
        side = RIGHT if k % 2 == 1 else LEFT
        out.append(Footstep(min(k, n - 1) * l_step, (0.5 if side == LEFT else -0.5) * w, 0.0, side))
    return out


__all__ = [
    "FootstepZmp",
    "YawedFootTrajectory",
    "check_footsteps",
    "footstep_gait",
    "plan_footsteps",
    "relative_pose",
    "stand_feet",
    "straight_footsteps",
]
