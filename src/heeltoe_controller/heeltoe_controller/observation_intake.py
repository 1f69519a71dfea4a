"""The controller node's observation intake, ROS-free: message stamps in nanoseconds
(:func:`heeltoe_msgs_py.lockstep.stamp_ns`), one tick's
set of sensor samples (converted and checked by :mod:`heeltoe_msgs_py.conversions`) -> an
:class:`Observation`, and the freshness check of the sensor topics."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from heeltoe_msgs_py.lockstep import stamp_ns  # noqa: F401 - re-exported (the node, tests)
from heeltoe_msgs_py.types import Observation, Wrench


def observation_from(entry: Mapping[str, Any], t: float, joints: str, left: str, right: str, imu: str,
                     odom: str) -> Observation:
    """The observation of one complete set ``entry`` (topic -> converted sample) at time ``t`` [s];
    a joint state without velocities or efforts counts them zero."""
    js, wl, wr = entry[joints], entry[left], entry[right]
    im, od = entry[imu], entry[odom]
    zeros = np.zeros(12)
    return Observation(
        t=t,
        q=js.position,
        dq=js.velocity if js.velocity is not None else zeros,
        tau=js.effort if js.effort is not None else zeros,
        wrench_l=Wrench(wl.force, wl.torque),
        wrench_r=Wrench(wr.force, wr.torque),
        imu_orientation=im.orientation_xyzw,
        imu_angular_velocity=im.angular_velocity,
        imu_linear_acceleration=im.linear_acceleration,
        base_position=od.position,
        base_orientation=od.orientation_xyzw,
        base_linear_velocity=od.linear_velocity,
        base_angular_velocity=od.angular_velocity,
    )


def stale_topics(last_stamp: Mapping[str, float], topics: Iterable[str], now: float,
                 timeout: float) -> list[tuple[str, float]]:
    """(topic, age [s]) of every topic whose newest sample (``last_stamp``: topic -> stamp [s]) is
    older than ``timeout`` at ``now``; a topic never received is infinitely old.  Nothing received
    at all is waiting, not stale: []."""
    if not last_stamp:
        return []
    out = []
    for name in topics:
        last = last_stamp.get(name)
        age = math.inf if last is None else now - last
        if age > timeout:
            out.append((name, age))
    return out


def stale_reason(stale: Iterable[tuple[str, float]], timeout: float) -> str:
    """The FAULT reason of :func:`stale_topics`' answer."""
    reason = "stale sensors: " + ", ".join(f"{n} ({a * 1e3:.0f} ms old)" for n, a in stale)
    return reason + f" > sensor_timeout {timeout * 1e3:.0f} ms"


def check_freshness(ctrl: Any, counters: Any, stale: list[tuple[str, float]], timeout: float, now: float) -> str:
    """The freshness check at the timer (``stale``: :func:`stale_topics`' answer at ``now`` [s]):
    stale sensors put ``ctrl`` in FAULT with the reason (kept in ``counters.fault_reason``):
    "stale" (no tick now: the held command stays); fresh ones end a FAULT: "fresh again"; else ""."""
    if stale:
        reason = stale_reason(stale, timeout)
        counters.fault_reason = reason
        ctrl.set_fault(reason, now)
        return "stale"
    if ctrl.state == "FAULT":
        ctrl.clear_fault(now)
        counters.fault_reason = ""
        return "fresh again"
    return ""
