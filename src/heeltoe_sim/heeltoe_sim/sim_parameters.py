"""The sim node's own parameters (rates, lockstep, pushes, stand height): their declarations
(:func:`parameter_specs`, ROS-free; the node declares them with
:func:`heeltoe_msgs_py.base_node.declare_specs`), read and validated here, as
:mod:`heeltoe_sim.realism_params` does for the realism ones, so that :mod:`heeltoe_sim.node` only
calls these functions (``node`` is that rclpy node; this module imports no rclpy).  A refused
value leaves the node as it was; the rates and the stand height take effect at the next
``/heeltoe_sim/reset`` (``REBUILD_PARAMS``)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any

from heeltoe_model.robot import RobotParams, default_robot_config_path, stand_pose
from heeltoe_msgs_py.lockstep import LOCKSTEP_TIMEOUT, RESEND_INTERVAL
from heeltoe_msgs_py.parameter_names import ParameterSpec, check_range
from heeltoe_sim.backend import SimError, check_rates

# parameter ranges
RANGES: dict[str, tuple[float, float]] = {
    "physics_rate_hz": (10.0, 20000.0),
    "control_rate_hz": (1.0, 2000.0),
    "real_time_factor": (0.01, 100.0),
    "push_duration": (0.001, 10.0),
    "stand_height": (0.3, 0.7),
    "lockstep_timeout": (0.01, 60.0),
    "lockstep_resend_interval": (0.005, 60.0),
    "lockstep_rate_limit": (0.0, 100.0),
}
REBUILD_PARAMS = ("physics_rate_hz", "control_rate_hz", "stand_height")


@dataclass(frozen=True)
class SimSettings:
    physics_rate_hz: float
    control_rate_hz: float
    lockstep: bool
    real_time_factor: float
    push_duration: float
    stand_height: float
    lockstep_timeout: float
    lockstep_resend_interval: float = RESEND_INTERVAL
    lockstep_rate_limit: float = 0.0  # lockstep never faster than this x real time (0: as fast as possible)


def parameter_specs() -> tuple[ParameterSpec, ...]:
    """The sim's own parameters in declaration order (the realism ones:
    :func:`heeltoe_sim.realism_params.parameter_specs`)."""
    P, R = ParameterSpec, RANGES
    return (
        P("physics_rate_hz", 1000.0, "physics rate [Hz]; physics_rate_hz / control_rate_hz must be an integer; "
          "applied at the next reset", *R["physics_rate_hz"]),
        P("control_rate_hz", 200.0, "control tick rate [Hz] (set it to the controller's rate_hz); applied at the "
          "next reset", *R["control_rate_hz"]),
        P("lockstep", True, "true: step each tick only after the controller's command for it arrived "
          "(deterministic); false: real time"),
        P("real_time_factor", 1.0, "sim seconds per wall second in real-time mode (and while no controller is "
          "there)", *R["real_time_factor"]),
        P("gui", False, "open the PyBullet GUI (needs a display)", read_only=True),
        P("push_duration", 0.1, "duration of a /heeltoe_sim/push [s]", *R["push_duration"]),
        P("stand_height", 0.55, "base_link height of the stand pose at reset [m]; applied at the next reset",
          *R["stand_height"]),
        P("lockstep_timeout", LOCKSTEP_TIMEOUT, "lockstep: wall time to wait for the tick's command before "
          "holding the last one [s]", *R["lockstep_timeout"]),
        P("lockstep_resend_interval", RESEND_INTERVAL, "lockstep: wall time after which an unanswered tick's "
          "observation is published again [s]", *R["lockstep_resend_interval"]),
        P("lockstep_rate_limit", 0.0, "lockstep: never run faster than this x real time (0: as fast as the machine "
          "allows; walk.py: 1 for walks with online inputs, whose planner latency is wall time)",
          *R["lockstep_rate_limit"]),
        P("robot_config", str(default_robot_config_path()), "robot description YAML (config/robot.yaml)",
          read_only=True),
        P("thread_priority", 0, "SCHED_FIFO priority of the stepping thread while it waits for a controller in "
          "lockstep, and of the command thread (0: the normal scheduler; heeltoe_msgs_py.realtime)", 0, 99,
          read_only=True),
    )


def read(node: Any) -> SimSettings:
    """The node's current settings."""
    g = lambda n: node.get_parameter(n).value  # noqa: E731
    return SimSettings(
        physics_rate_hz=float(g("physics_rate_hz")),
        control_rate_hz=float(g("control_rate_hz")),
        lockstep=bool(g("lockstep")),
        real_time_factor=float(g("real_time_factor")),
        push_duration=float(g("push_duration")),
        stand_height=float(g("stand_height")),
        lockstep_timeout=float(g("lockstep_timeout")),
        lockstep_resend_interval=float(g("lockstep_resend_interval")),
        lockstep_rate_limit=float(g("lockstep_rate_limit")),
    )


def check_settings(s: SimSettings, robot: RobotParams) -> str | None:
    """Why ``s`` is refused (ranges, the integer rate ratio, the stand height's reach), or None."""
    for name, (lo, hi) in RANGES.items():
        reason = check_range(name, getattr(s, name), lo, hi)
        if reason:
            return reason
    try:
        check_rates(s.physics_rate_hz, s.control_rate_hz)
    except SimError as err:
        return str(err)
    try:
        stand_pose(robot, s.stand_height)
    except ValueError as err:
        return f"stand_height = {s.stand_height}: {err}"
    return None


def refusal(current: SimSettings, changes: Iterable[tuple[str, Any]], robot: RobotParams) -> str | None:
    """Why the candidate set ``changes`` ((name, value) of the on-set callback) on top of
    ``current`` is refused, or None (the realism parameters are checked by
    :func:`heeltoe_sim.realism_params.check`)."""
    values: dict[str, object] = {}
    for name, value in changes:
        if name in RANGES:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f"{name} = {value!r} must be a number"
            values[name] = float(value)
        elif name == "lockstep":
            if not isinstance(value, bool):
                return f"lockstep = {value!r} must be a bool"
            values[name] = value
    return check_settings(replace(current, **values), robot)  # type: ignore[arg-type]


def needs_rebuild(old: SimSettings, new: SimSettings) -> bool:
    """Whether going from ``old`` to ``new`` needs a new world (applied at the next reset)."""
    return any(getattr(new, n) != getattr(old, n) for n in REBUILD_PARAMS)
