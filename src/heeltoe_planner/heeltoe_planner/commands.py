r"""Commands -> footsteps (issue #14): velocity commands and goal poses, pure functions (no ROS).

Both generators move a **body reference** ``B = (x, y, ψ)`` (in ``odom``; at rest the midpoint
of the feet and their mean yaw) by one displacement ``d = (d_x, d_y, d_ψ)`` per step, expressed
in B's own frame, and land the swing foot at

    B ⊕ (0, σ (w + |d_y|) / 2)   with yaw   ψ_B + σ |d_ψ| / 2          (σ = +1 left, -1 right)

so that, in steady stepping, the foot on the side of the motion leads: the stance widens to
``w + 2 |d_y|`` after its step and closes back to ``w`` after the other foot's, and the feet open
to ``2 |d_ψ|`` and close to parallel -- never crossing, the hip yaw joints taking half each
(hrpsys' ``goVelocity`` / ``goPos`` work alike).  Each step is ``d_x`` ahead of the stance foot,
so a constant d walks at ``d / t_s``.  The displacement is clipped to the gait's limits:
``|d_x| ≤ step_length`` (backward ``step_length / 2``), ``|d_y| ≤ max_lateral_step / 2``,
``|d_ψ| ≤ max_step_yaw / 2``.  A zero displacement brings the feet side by side around B (at most
two steps) and then stops (the thesis' end phase follows).

* :func:`velocity_footsteps` -- ``(v_x, v_y, ω_z)`` in base_link [m/s, m/s, rad/s] held for the
  next steps: ``d = clip(v t_s)``.
* :func:`goal_footsteps` -- a goal pose ``(x, y, ψ)`` in odom: turn towards it, walk to it
  (correcting the heading on the way), then the last ``NEAR_GOAL`` metres and the goal heading
  holonomically (forward, sideways and turning at once), then stop with the feet side by side
  around the goal.  The body reaches the goal exactly: the last displacement is the remainder.

:func:`goal_from_pose` and :func:`command_velocity` validate what ``/goal_pose`` and ``/cmd_vel``
would bring (frame, NaN, non-unit quaternion, stale or huge commands) before it gets here.

The output is a list of :class:`~heeltoe_model.footstep.Footstep` for
:func:`heeltoe_planner.turning.plan_footsteps` (which checks them again).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import PlanningError, WalkParams

TURN_THRESHOLD = 0.1  # [rad] heading error above which the walk to a goal starts by turning in place
NEAR_GOAL = 0.3  # [m] final approach to a goal: holonomic (forward, sideways and turning together)
REST_TOL = 1e-9  # [m, rad] a foot this close to its rest pose needs no step
MAX_GOAL_STEPS = 400


def wrap(a: float) -> float:
    """Angle wrapped to (-π, π] [rad]."""
    return math.atan2(math.sin(a), math.cos(a))


def body_pose(feet: Mapping[str, Footstep]) -> tuple[float, float, float]:
    """The body reference of two footsteps: their midpoint and mean yaw (x, y, ψ) [m, m, rad]."""
    lf, rf = feet[LEFT], feet[RIGHT]
    return 0.5 * (lf.x + rf.x), 0.5 * (lf.y + rf.y), lf.yaw + 0.5 * wrap(rf.yaw - lf.yaw)


def compose(b: tuple[float, float, float], d: tuple[float, float, float]) -> tuple[float, float, float]:
    """b ⊕ d: the displacement d, given in b's frame, applied to b (planar poses)."""
    c, s = math.cos(b[2]), math.sin(b[2])
    return b[0] + c * d[0] - s * d[1], b[1] + s * d[0] + c * d[1], b[2] + d[2]


def clip_displacement(d: Sequence[float], params: WalkParams) -> tuple[float, float, float]:
    """The per-step body displacement clipped to the gait's limits (module docstring)."""
    if len(d) != 3 or not all(math.isfinite(float(v)) for v in d):
        raise PlanningError(f"displacement {tuple(d)} must be three finite numbers (x, y, yaw)")
    dx = min(max(float(d[0]), -0.5 * params.step_length), params.step_length)
    lim_y, lim_psi = 0.5 * params.max_lateral_step, 0.5 * params.max_step_yaw
    return dx, min(max(float(d[1]), -lim_y), lim_y), min(max(float(d[2]), -lim_psi), lim_psi)


def _target(body: tuple[float, float, float], side: str, d: tuple[float, float, float], params: WalkParams) -> Footstep:
    sg = 1.0 if side == LEFT else -1.0
    x, y, _ = compose(body, (0.0, sg * 0.5 * (params.step_width + abs(d[1])), 0.0))
    return Footstep(x, y, body[2] + sg * 0.5 * abs(d[2]), side)


def _limited(
    cur: Mapping[str, Footstep], target: Footstep, params: WalkParams, robot: RobotParams | None
) -> Footstep:
    """``target`` brought within the limits relative to the stance foot (what
    :func:`heeltoe_planner.turning.check_footsteps` asks): forward ±step_length, width in
    [step_width, step_width + max_lateral_step], yaw ±max_step_yaw; with ``robot``, a step that
    would still collide with the stance foot (or pass through it) turns less (yaw halved, then
    zero), then steps wider, then shorter."""
    from heeltoe_planner.turning import check_footsteps, relative_pose

    side = target.side
    stance = cur[_other(side)]
    sg = 1.0 if side == LEFT else -1.0
    fwd, lat, dyaw = relative_pose(stance, target)
    fwd = min(max(fwd, -params.step_length), params.step_length)
    lat = sg * min(max(sg * lat, params.step_width), params.step_width + params.max_lateral_step)
    dyaw = min(max(dyaw, -params.max_step_yaw), params.max_step_yaw)
    out = target
    wide = sg * (params.step_width + params.max_lateral_step)
    for f_scale, y_scale, lat_c in ((1.0, 1.0, lat), (1.0, 0.5, lat), (1.0, 0.0, lat), (1.0, 0.5, 0.5 * (lat + wide)),
                                    (1.0, 0.0, wide), (0.5, 0.0, wide), (0.0, 0.0, wide)):
        x, y, _ = compose((stance.x, stance.y, stance.yaw), (f_scale * fwd, lat_c, 0.0))
        out = Footstep(x, y, stance.yaw + y_scale * dyaw, side)
        if robot is None:
            return out
        try:
            check_footsteps([out], cur, params, robot)
            return out
        except PlanningError:
            continue
    return out


def _close(a: Footstep, b: Footstep) -> bool:
    return abs(a.x - b.x) <= REST_TOL and abs(a.y - b.y) <= REST_TOL and abs(a.yaw - b.yaw) <= REST_TOL


def _other(side: str) -> str:
    return RIGHT if side == LEFT else LEFT


def _check_feet(feet: Mapping[str, Footstep], next_swing: str) -> None:
    if next_swing not in (LEFT, RIGHT):
        raise PlanningError(f"next_swing = {next_swing!r} must be 'l_' or 'r_'")
    for side in (LEFT, RIGHT):
        if side not in feet or feet[side].side != side:
            raise PlanningError(f"feet must give the {side} footstep")


def rest_footsteps(
    feet: Mapping[str, Footstep],
    next_swing: str,
    params: WalkParams,
    body: tuple[float, float, float] | None = None,
    alternate: bool = False,
) -> list[Footstep]:
    """The (at most two) steps that bring the feet side by side around ``body`` (default: their
    own body reference): ``next_swing`` first, each foot only if it is not there yet; [] if both
    are.  ``alternate``: the list must start with ``next_swing`` (it continues a list whose last
    step was the other foot), so that foot steps in place if only the other one must move."""
    _check_feet(feet, next_swing)
    b = body_pose(feet) if body is None else body
    zero = (0.0, 0.0, 0.0)
    first, second = _target(b, next_swing, zero, params), _target(b, _other(next_swing), zero, params)
    need1 = not _close(feet[next_swing], first)
    need2 = not _close(feet[_other(next_swing)], second)
    out: list[Footstep] = []
    if need1 or (need2 and alternate):
        out.append(first)
    if need2:
        out.append(second)
    return out


class _Stepper:
    """The steps of one generator: the feet ``cur``, the next swing ``side``, the body reference
    ``body`` (start: the feet's) and the footsteps so far ``out``."""

    def __init__(
        self, feet: Mapping[str, Footstep], next_swing: str, params: WalkParams, robot: RobotParams | None
    ) -> None:
        self.cur, self.side, self.body = dict(feet), next_swing, body_pose(feet)
        self.params, self.robot = params, robot
        self.out: list[Footstep] = []

    def step(self, d: tuple[float, float, float]) -> None:
        """Move the body by ``d`` and land the swing foot at its target (:func:`_limited`)."""
        self.body = compose(self.body, d)
        f = _limited(self.cur, _target(self.body, self.side, d, self.params), self.params, self.robot)
        self.out.append(f)
        self.cur[self.side] = f
        self.side = _other(self.side)

    def closed(self, body: tuple[float, float, float] | None) -> list[Footstep]:
        """The footsteps so far and then the steps to rest around ``body`` (:func:`rest_footsteps`)."""
        self.out.extend(rest_footsteps(self.cur, self.side, self.params, body=body, alternate=bool(self.out)))
        return self.out


def velocity_footsteps(
    feet: Mapping[str, Footstep],
    next_swing: str,
    cmd: Sequence[float],
    params: WalkParams,
    n_steps: int = 4,
    *,
    then_rest: bool = False,
    robot: RobotParams | None = None,
) -> list[Footstep]:
    """The next ``n_steps`` footsteps for the velocity command ``cmd = (v_x, v_y, ω_z)`` held
    constant (base_link axes, [m/s, m/s, rad/s]), starting with ``next_swing``.  A zero command
    gives the steps to rest (feet side by side, at most two) and then nothing.  ``then_rest``:
    append the steps to rest around the last body reference (the command then stops).
    ``robot``: also keep clear of the stance foot (see :func:`_limited`)."""
    _check_feet(feet, next_swing)
    if len(cmd) != 3 or not all(math.isfinite(float(v)) for v in cmd):
        raise PlanningError(f"velocity command {tuple(cmd)} must be three finite numbers (v_x, v_y, ω_z)")
    d = clip_displacement([float(v) * params.step_time for v in cmd], params)
    if d == (0.0, 0.0, 0.0):
        return rest_footsteps(feet, next_swing, params)
    walk = _Stepper(feet, next_swing, params, robot)
    for _ in range(int(n_steps)):
        walk.step(d)
    return walk.closed(walk.body) if then_rest else walk.out


def goal_footsteps(
    feet: Mapping[str, Footstep],
    next_swing: str,
    goal: Sequence[float],
    params: WalkParams,
    *,
    robot: RobotParams | None = None,
) -> list[Footstep]:
    """All footsteps from ``feet`` to rest at the goal pose ``(x, y, ψ)`` in odom: turn towards
    it, walk, turn to its heading, stop (module docstring).  Raises :class:`PlanningError` for a
    malformed goal or one that takes more than ``MAX_GOAL_STEPS`` steps."""
    _check_feet(feet, next_swing)
    if len(goal) != 3 or not all(math.isfinite(float(v)) for v in goal):
        raise PlanningError(f"goal {tuple(goal)} must be three finite numbers (x, y, yaw)")
    gx, gy = float(goal[0]), float(goal[1])
    walk = _Stepper(feet, next_swing, params, robot)
    body = walk.body
    g_psi = body[2] + wrap(float(goal[2]) - body[2])  # the goal yaw nearest to the current yaw (no extra turns)
    for _ in range(MAX_GOAL_STEPS):
        body = walk.body
        ex, ey = gx - body[0], gy - body[1]
        dist = math.hypot(ex, ey)
        c, s = math.cos(body[2]), math.sin(body[2])
        if dist > NEAR_GOAL:
            herr = wrap(math.atan2(ey, ex) - body[2])
            if abs(herr) > TURN_THRESHOLD:
                d = clip_displacement((0.0, 0.0, herr), params)
            else:
                d = clip_displacement((min(dist - 0.5 * NEAR_GOAL, params.step_length), 0.0, herr), params)
        else:
            d = clip_displacement((c * ex + s * ey, -s * ex + c * ey, g_psi - body[2]), params)
        if max(abs(d[0]), abs(d[1]), abs(d[2])) <= REST_TOL:
            break
        walk.step(d)
    else:
        raise PlanningError(f"goal ({gx}, {gy}, {goal[2]}) needs more than {MAX_GOAL_STEPS} steps")
    return walk.closed((gx, gy, g_psi) if walk.out else None)


GOAL_FRAME = "odom"
QUAT_NORM_TOL = 1e-3  # |‖q‖ - 1| above this: not a unit quaternion
PLANAR_TOL = 0.02  # [rad] a goal orientation tilted more than this out of the ground plane is refused
CMD_VEL_TIMEOUT = 0.5  # [s] default age after which a velocity command counts as zero
MAX_SPEED = 10.0  # [m/s, rad/s] a command component beyond this is malformed, not just large


def goal_from_pose(frame_id: str, position: Sequence[float], quaternion_xyzw: Sequence[float]) -> tuple[float, float, float]:
    """A ``/goal_pose`` (PoseStamped) as the planar goal ``(x, y, ψ)`` in odom, or
    :class:`PlanningError` naming what is wrong: a frame other than ``odom`` (empty counts as
    odom), non-finite numbers, a quaternion that is not unit (``|‖q‖ - 1| > QUAT_NORM_TOL``), an
    orientation tilted out of the ground plane (roll / pitch beyond ``PLANAR_TOL``).  z is ignored."""
    if frame_id not in ("", GOAL_FRAME):
        raise PlanningError(f"goal frame_id = {frame_id!r} must be {GOAL_FRAME!r}")
    vals = [float(v) for v in position] + [float(v) for v in quaternion_xyzw]
    if len(vals) != 7 or not all(math.isfinite(v) for v in vals):
        raise PlanningError(f"goal pose {tuple(vals)} must be a finite position (3) and quaternion (4)")
    qx, qy, qz, qw = vals[3:]
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if abs(norm - 1.0) > QUAT_NORM_TOL:
        raise PlanningError(f"goal orientation has norm {norm:.6f}: not a unit quaternion (tolerance {QUAT_NORM_TOL})")
    qx, qy, qz, qw = qx / norm, qy / norm, qz / norm, qw / norm
    tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))  # angle of its z axis from vertical
    if tilt > PLANAR_TOL:
        raise PlanningError(f"goal orientation is tilted {tilt:.4f} rad out of the ground plane (limit {PLANAR_TOL} rad)")
    return vals[0], vals[1], math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def command_velocity(
    cmd: Sequence[float], age: float | None = None, timeout: float = CMD_VEL_TIMEOUT
) -> tuple[float, float, float]:
    """A ``/cmd_vel`` twist ``(v_x, v_y, ω_z)`` as the command to step with: zero if it is older
    than ``timeout`` [s] (``age`` None: no stamp, taken as fresh), :class:`PlanningError` if a
    component is non-finite or beyond ``MAX_SPEED`` (malformed; the gait's limits then clip what
    is left, :func:`clip_displacement`); also one stamped more than ``timeout`` in the future
    (``age < -timeout``: it would never go stale)."""
    vals = tuple(float(v) for v in cmd)
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise PlanningError(f"velocity command {vals} must be three finite numbers (v_x, v_y, ω_z)")
    if max(abs(v) for v in vals) > MAX_SPEED:
        raise PlanningError(f"velocity command {vals} has a component beyond {MAX_SPEED} (m/s or rad/s)")
    if age is not None and math.isfinite(age) and age < -timeout:
        raise PlanningError(f"velocity command stamped {-age:.3f} s in the future (more than cmd_vel_timeout = {timeout} s)")
    if age is not None and (not math.isfinite(age) or age > timeout):
        return 0.0, 0.0, 0.0
    return vals[0], vals[1], vals[2]


__all__ = [
    "body_pose",
    "clip_displacement",
    "command_velocity",
    "compose",
    "goal_from_pose",
    "goal_footsteps",
    "rest_footsteps",
    "velocity_footsteps",
    "wrap",
]
