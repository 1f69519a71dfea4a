"""rclpy helpers of the walk's phases (the rest of :mod:`heeltoe_walk.ros` goes through
:class:`heeltoe_walk.ros.probe.GraphProbe` and the message packages)."""

from __future__ import annotations

from typing import Any


def all_acked(pub: Any, timeout_s: float) -> bool:
    """Every matched reader of the reliable publisher ``pub`` acknowledged what it sent, within ``timeout_s`` [s] wall."""
    from rclpy.duration import Duration

    return bool(pub.wait_for_all_acked(timeout=Duration(seconds=timeout_s)))
