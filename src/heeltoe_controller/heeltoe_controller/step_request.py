"""The controller node's step request decision, ROS-free: the trunk velocity the step monitor
(:mod:`heeltoe_controller.step_adjust`) compares with the plan, and the log line of a request.

With ``step_adjustment`` (default true) every WALKING tick in single support compares the measured
capture point (the trunk state source's position and velocity) with the plan's; when the plan
can't absorb the deviation (neither the stance ankle nor the planned next footstep), the node
publishes a step request (move the next free footstep by at most ``step_adjustment_max`` per
axis) and the planner answers with a plan update spliced in as any other (``step_requests``,
``last_step_request`` in ``/diagnostics``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from heeltoe_controller.step_adjust import StepMonitor, StepRequest


def trunk_velocity(source: str, odom_velocity: Any, estimator: Any, p: np.ndarray, t: float,
                   last: tuple[float, np.ndarray] | None) -> np.ndarray | None:
    """The trunk velocity [m/s] of the trunk state ``source``: odometry's, the estimator's, else the
    finite difference of the position ``p`` at ``t`` to ``last`` = (t, p) of the previous tick
    (None when there is none yet)."""
    if source == "odom":
        return np.asarray(odom_velocity, dtype=float)
    if source == "estimator" and estimator is not None:
        return np.asarray(estimator.v, dtype=float)
    if last is not None and t > last[0]:
        return (p - last[1]) / (t - last[0])
    return None


def request_message(req: StepRequest) -> str:
    """The log line of a step request."""
    return (f"capture point error ({req.xi_error[0]:+.3f}, {req.xi_error[1]:+.3f}) m at plan t = {req.t:.3f} s "
            f"({req.xi_error_touchdown[0]:+.3f}, {req.xi_error_touchdown[1]:+.3f}) m at the touchdown at "
            f"{req.touchdown_time:.3f} s is beyond the plan: step request "
            f"({req.displacement[0]:+.3f}, {req.displacement[1]:+.3f}) m")


class StepWatch:
    """The step monitor after each tick (its command is out): WALKING, with a trunk position
    estimate and a reference grid, the monitor's answer; else None (and no finite difference
    across the gap)."""

    def __init__(self, monitor: StepMonitor) -> None:
        self.monitor = monitor
        self.last_p: tuple[float, np.ndarray] | None = None  # (t, p): finite-difference velocity

    def update(self, ctrl: Any, odom_velocity: Any, out: Any, t: float) -> StepRequest | None:
        """``ctrl``: the :class:`PreviewController` after the tick, ``out`` its output at ``t`` [s]."""
        mon = self.monitor
        p = out.trunk_position_estimate
        if not mon.config.enabled or ctrl.state != "WALKING" or p is None:
            self.last_p = None
            return None
        p = np.asarray(p, dtype=float)
        last, self.last_p = self.last_p, (t, p)
        v = trunk_velocity(ctrl.config.trunk_state_source, odom_velocity, ctrl.estimator, p, t, last)
        if v is None:
            return None
        grid = ctrl.grid
        if grid is None or out.tick < 0:
            return None
        return mon.update(grid, int(out.tick), float(grid.t[min(int(out.tick), grid.size - 1)]), p, v)
