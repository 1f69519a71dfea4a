"""Loop timing of a walk: the real-time factor Δ(sim time of ``/clock``) / Δ(receive wall time),
the controller's last ``/diagnostics`` values and the wall period of ``/joint_commands``."""

from __future__ import annotations

from typing import Any

import numpy as np

from heeltoe_msgs_py import diagnostics as dg
from heeltoe_msgs_py.contract import NODE_CONTROLLER
from heeltoe_walk.metrics.walk_data import WalkData

TICK_KEY_PARTS = ("p50", "p99", "tick", "period", "overrun", "jitter")  # controller keys shown as tick timing


def parse_number(text: str) -> float | str:
    """``text`` as a float when it is one, else unchanged."""
    try:
        return float(text)
    except (TypeError, ValueError):
        return text


def timing(d: WalkData, t0: float, t_end: float) -> dict[str, Any]:
    """``controller_state``, ``timing`` and ``real_time_factor`` metrics of the walk."""
    rtf = None
    if d.clock_sim.size >= 2 and d.clock_wall[-1] > d.clock_wall[0]:
        rtf = float((d.clock_sim[-1] - d.clock_sim[0]) / (d.clock_wall[-1] - d.clock_wall[0]))
    controller_diag: dict[str, Any] = {}
    controller_state = None
    for entry in d.diagnostics:
        if NODE_CONTROLLER in entry["name"]:
            controller_diag.update({k: parse_number(v) for k, v in entry["values"].items()})
            controller_state = entry["values"].get(dg.STATE, entry["message"])
    tick_wall = np.diff(d.cmd_wall[(d.cmd_t >= t0) & (d.cmd_t <= t_end)]) if d.cmd_t.size else np.zeros(0)
    loop = {
        "real_time_factor": rtf,
        "controller_diagnostics": controller_diag,
        "controller_tick_keys": {k: v for k, v in controller_diag.items() if any(x in k for x in TICK_KEY_PARTS)},
        "command_wall_period_ms_p50": float(np.percentile(tick_wall, 50) * 1e3) if tick_wall.size else None,
        "command_wall_period_ms_p99": float(np.percentile(tick_wall, 99) * 1e3) if tick_wall.size else None,
    }
    return {"controller_state": controller_state, "timing": loop, "real_time_factor": rtf}
