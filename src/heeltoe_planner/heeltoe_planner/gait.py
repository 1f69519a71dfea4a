"""Gait generation: footsteps and the phase timeline (thesis section 2.3, eq. 3.1-3.3).

Footsteps (eq. 3.1-3.3)
-----------------------
The thesis' Heaviside model of the foot positions (time origin of the steps, see below)::

    x_left (τ) = Σ_{i=1}^{N/2-1} 2 l_step u(τ - 2 i t_s)        + l_step u(τ - N t_s)      (3.1)
    x_right(τ) = Σ_{i=1}^{N/2-1} 2 l_step u(τ - (2 i + 1) t_s) + l_step u(τ - t_s)         (3.2)
    y_left = -w/2 (thesis, y right)  ->  +w/2 here (REP-103, y left);  y_right = -w/2       (3.3)

so the right foot moves first by l_step, then the feet alternate with 2 l_step each, and the
last step (step N, the left foot) is l_step again, so both feet end at x = (N - 1) l_step.
``x`` of a :class:`Footstep` is the sole frame (the ankle point on the ground): the heel edge is
at ``x + heel_offset = x - η l_f`` and the toe edge at ``x + toe_offset = x + (1 - η) l_f``.
(The thesis measures x at the heel; with both feet starting at the same x this is only a
constant shift of every foot by η l_f, so the two readings give the same gait.)

Timeline (section 2.3) and the mapping to the thesis' indices
------------------------------------------------------------
Plan time t starts at 0 at the beginning of the start phase::

    start            [0, t_start)                        both feet flat, ZMP: centre -> left foot
    step k = 1..N:   SS_k [T_k, T_k + t_ss)              T_k = t_start + (k - 1) t_s
                     DS_k [T_k + t_ss, T_k + t_s)
    end              [t_start + N t_s, t_start + N t_s + t_end]   both feet flat, ZMP -> centre

In SS_k the swing foot is the right foot for odd k and the left foot for even k (right foot
first, eq. 3.2), the support foot is the other one.  DS_k follows the landing of step k: its
rear foot is SS_k's support foot, its front foot the foot that just landed.

The thesis' x_side(k t_s) is "the position of that foot after k steps" (k = 0..N).
``foot_at(side, t)`` is that Heaviside model in plan time: a foot's footstep changes at the
LIFT-OFF of its step (the beginning of SS_k), so a swinging foot reports the footstep it is
heading to.  Equivalently x_side(τ) of eq. 3.1-3.2 with τ = t - t_start + t_s.

The thesis' Periods Of Gait (section 3.2): POG i (i = 1..N/2) = "single support of left foot,
first double support, single support of right foot, second double support" = our
SS_{2i-1}, DS_{2i-1}, SS_{2i}, DS_{2i}, starting at t_offset = t_start + 2 (i - 1) t_s.
Typos in 3.2 resolved by this derivation (each checked against the gait above):

* t_offset = 2(i - 2) t_step + t_is must be 2(i - 1) t_s + t_is (POG i begins after 2(i-1) steps).
* 3.2.3 says "the left foot will be the only support foot"; it is the RIGHT foot (SS_{2i}).
* (3.9): x_lower = x_right((2i - 2) t_s) must be x_right((2i - 1) t_s) (the right foot does not
  move between the two, the lower bound is its heel after step 2i - 1, like x_upper).
* (3.11): the front foot of the second DS is the LEFT foot: x_upper = x_left(2 i t_s) (heel),
  x_lower = x_right((2i - 1) t_s) + l_f (toe of the rear right foot); the thesis swaps the sides.
* 3.2.4's interval "t_offset + t ∈ (t_s + t_ss, t_offset + 2 t_s)" is t ∈ [t_offset + t_s + t_ss,
  t_offset + 2 t_s).

``Phase.step_index``: 0 for the start phase, k for SS_k / DS_k, N + 1 for the end phase.
Phases are half-open [t0, t1); the last one also contains its t1 (= ``Gait.duration``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError, PlanningError, WalkParams

BOTH = "both"
PHASE_KINDS = ("start", "ss", "ds", "end")


@dataclass(frozen=True)
class Phase:
    """One phase of the walk (section 2.3).

    kind: 'start' | 'ss' | 'ds' | 'end';  [t0, t1) [s];  support: 'l_', 'r_' or 'both';
    swing: the swinging foot in SS, else None;  step_index: 0 (start), k (SS_k, DS_k), N+1 (end).
    feet: the footstep each foot stands on during the phase (for the swing foot in SS: the one
    it lifted off from).  SS: swing_from / swing_to = the swing foot's footsteps.  DS: rear /
    front = the rear foot (SS_k's support foot, rolling over its toe) and the front foot (just
    landed on its heel); in the closing DS_N (``last_step``) both are at the same x and the rear
    foot stays flat (see :mod:`heeltoe_planner.support_polygon`).  index: position in
    ``Gait.phases``.
    """

    kind: str
    t0: float
    t1: float
    support: str
    swing: str | None
    step_index: int
    index: int = 0
    feet: Mapping[str, Footstep] = field(default_factory=dict)
    swing_from: Footstep | None = None
    swing_to: Footstep | None = None
    rear: Footstep | None = None
    front: Footstep | None = None
    last_step: bool = False  # True for SS_N and DS_N (the left foot closes next to the right one)

    @property
    def duration(self) -> float:
        """t1 - t0 [s]."""
        return self.t1 - self.t0

    @property
    def support_foot(self) -> Footstep | None:
        """SS: the support foot's footstep; otherwise None."""
        return self.feet[self.support] if self.kind == "ss" else None


@dataclass(frozen=True, eq=False)
class Gait:
    """Footsteps and phases of one straight walk (eq. 3.1-3.3, section 2.3).

    params: the walking parameters; robot: the robot; footsteps[side]: that foot's footsteps in
    time order, [0] the initial pose (thesis x_side(k t_s) for the k at which it moved);
    phases: start, SS_1, DS_1, ..., SS_N, DS_N, end.  Compared and hashed by identity (so
    derived data such as the support polygons can be cached per gait).
    """

    params: WalkParams
    robot: RobotParams
    footsteps: Mapping[str, Sequence[Footstep]]
    phases: Sequence[Phase]
    boundaries: np.ndarray = field(repr=False)  # (len(phases)+1,) phase start times + duration [s]

    @property
    def duration(self) -> float:
        """t_start + N t_s + t_end [s]."""
        return float(self.boundaries[-1])

    @property
    def n_steps(self) -> int:
        return int(self.params.n_steps)

    def phase_index(self, t: float | np.ndarray) -> int | np.ndarray:
        """Index into ``phases`` of the phase containing t (half-open, the last one closed).

        Vectorised: an array of t gives an int array.  t outside [0, duration] raises
        :class:`PlanningError` naming the value.
        """
        t_arr = np.asarray(t, dtype=float)
        tol = 1e-12 * max(1.0, self.duration)
        if np.any(t_arr < -tol) or np.any(t_arr > self.duration + tol):
            bad = t_arr[(t_arr < -tol) | (t_arr > self.duration + tol)].ravel()[0]
            raise PlanningError(f"t = {bad} s is outside the plan [0, {self.duration}] s")
        idx = np.searchsorted(self.boundaries, t_arr, side="right") - 1
        idx = np.clip(idx, 0, len(self.phases) - 1)
        return int(idx) if idx.ndim == 0 else idx

    def phase_at(self, t: float) -> Phase:
        """The phase containing t [s]."""
        return self.phases[int(self.phase_index(float(t)))]

    def foot_at(self, side: str, t: float) -> Footstep:
        """Heaviside model (eq. 3.1-3.2): the footstep ``side`` stands on or is heading to at t."""
        if side not in (LEFT, RIGHT):
            raise PlanningError(f"side = {side!r} must be 'l_' or 'r_'")
        return self._heading(self.phase_at(t), side)

    def foot_poses(self, side: str, t: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`foot_at`: rows (x, y, yaw) of the footstep per time, shape (N, 3)."""
        table = np.array([[f.x, f.y, f.yaw] for f in (self._heading(ph, side) for ph in self.phases)])
        return table[np.atleast_1d(np.asarray(self.phase_index(np.atleast_1d(np.asarray(t, dtype=float)))))]

    @staticmethod
    def _heading(ph: Phase, side: str) -> Footstep:
        if ph.kind == "ss" and ph.swing == side:
            assert ph.swing_to is not None
            return ph.swing_to
        return ph.feet[side]

    def sample_times(self, dt: float | None = None) -> np.ndarray:
        """0, dt, 2 dt, ... up to and including ``duration`` (dt = params.sample_time) [s]."""
        dt = self.params.sample_time if dt is None else float(dt)
        n = int(math.floor(self.duration / dt + 1e-9))
        t = np.arange(n + 1) * dt
        if self.duration - t[-1] > 1e-9:
            t = np.append(t, self.duration)
        else:
            t[-1] = self.duration
        return t

    def phases_of_kind(self, kind: str) -> list[Phase]:
        return [p for p in self.phases if p.kind == kind]


def _stance_y(params: WalkParams) -> dict[str, float]:
    """Eq. 3.3 mirrored to REP-103: left foot at +w/2, right at -w/2 [m]."""
    return {LEFT: 0.5 * params.step_width, RIGHT: -0.5 * params.step_width}


def plan_gait(params: WalkParams, robot: RobotParams) -> Gait:
    """Footsteps (eq. 3.1-3.3) and the phase timeline (section 2.3) for ``params``.

    Raises :class:`InfeasibleGaitError` if the feet would overlap laterally (w < u).
    """
    if params.step_width < robot.foot_width:
        raise InfeasibleGaitError(
            f"step_width = {params.step_width} m is smaller than the foot width u = {robot.foot_width} m: "
            "the feet would overlap (eq. 3.3, 3.5)"
        )
    n = int(params.n_steps)
    l_step = params.step_length
    y0 = _stance_y(params)
    start = {s: Footstep(0.0, y0[s], 0.0, s) for s in (LEFT, RIGHT)}
    steps = []
    for k in range(1, n + 1):
        swing = RIGHT if k % 2 == 1 else LEFT
        # step k moves the foot by l_step (k = 1, N) or 2 l_step and lands it at min(k, N-1) l_step
        # (computed directly, so both feet end at exactly the same x)
        steps.append(Footstep(min(k, n - 1) * l_step, y0[swing], 0.0, swing))
    return step_timeline(steps, start, params, robot)


def step_timeline(steps: Sequence[Footstep], start: Mapping[str, Footstep], params: WalkParams, robot: RobotParams) -> Gait:
    """The phase timeline (section 2.3) of the footsteps ``steps`` from the stance ``start``:
    the start phase, SS_k / DS_k per step (the swing foot is ``steps[k-1].side``, landing on
    that footstep; ``last_step`` marks the final SS / DS, the closing step) and the end phase.
    Not checked (see :func:`plan_gait`, :func:`heeltoe_planner.turning_gait.footstep_gait`)."""
    t_s, t_ss = params.step_time, params.t_ss
    footsteps: dict[str, list[Footstep]] = {s: [start[s]] for s in (LEFT, RIGHT)}
    phases: list[Phase] = []
    bounds = [0.0]

    def add(**kw: object) -> Phase:
        ph = Phase(index=len(phases), **kw)  # type: ignore[arg-type]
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
