"""How far the walk got: steps completed, ground-truth touchdowns, the trunk's final position,
distance and speed against the plan.

Step k (k = 1..N, right foot first, eq. 3.1-3.2) ends at ``t0 + start_time + k step_time``; it
counts when that instant lies before the fall (or the end of the recording).  A touchdown is a
contact onset of a foot that moved forward by more than a quarter step since its previous contact.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from heeltoe_msgs_py.contract import SIDES
from heeltoe_walk.metrics.sampling import contact_intervals
from heeltoe_walk.metrics.walk_data import WalkData


def steps_completed(plan: Mapping[str, Any], t0: float, t_valid: float) -> int:
    """Planned steps that end at or before ``t_valid`` [s, sim time]."""
    n_steps = int(plan["n_steps"])
    step_ends = t0 + float(plan["start_time"]) + float(plan["step_time"]) * np.arange(1, n_steps + 1)
    return int(np.sum(step_ends <= t_valid + 1e-9))


def touchdowns(
    js_t: np.ndarray, contact: Mapping[str, np.ndarray], sole_pos: Mapping[str, np.ndarray], step_length: float, t_valid: float
) -> int:
    """Contact onsets (up to ``t_valid``) of a foot more than ``step_length / 4`` ahead of its previous contact."""
    count = 0
    for s in SIDES:
        last_x = None
        for a, _b in contact_intervals(contact[s], js_t):
            x = float(sole_pos[s][a, 0])
            if last_x is not None and a > 0 and x - last_x > 0.25 * step_length and js_t[a] <= t_valid:
                count += 1
            last_x = x
    return count


def trunk_progress(
    d: WalkData, plan: Mapping[str, Any], t0: float, t_plan_end: float, t_valid: float
) -> dict[str, Any]:
    """Final trunk position at the plan's end (the recording runs on for as long as walk.py takes
    to stop it), its error to the planned one, distance and walking speed (actual and planned)."""
    have_plan = d.plan_com_t.size > 0
    n_steps = int(plan["n_steps"])
    t_last = float(d.odom_t[-1])

    def x_at(t: float) -> float:
        return float(np.interp(t, d.odom_t, d.base_pos[:, 0]))

    i_fin = max(0, int(np.searchsorted(d.odom_t, min(t_plan_end, t_last) + 1e-9, side="right")) - 1)
    final_pos = d.base_pos[i_fin]
    planned_final = d.plan_com_pos[-1] if have_plan else None
    final_error = float(np.linalg.norm(final_pos[:2] - planned_final[:2])) if planned_final is not None else None
    achieved_distance = float(final_pos[0] - x_at(t0))
    planned_distance = float(d.plan_com_pos[-1, 0] - d.plan_com_pos[0, 0]) if have_plan else None
    t_walk_a = t0 + float(plan["start_time"])
    t_walk_b = min(t0 + float(plan["start_time"]) + n_steps * float(plan["step_time"]), t_valid)
    speed = (x_at(t_walk_b) - x_at(t_walk_a)) / (t_walk_b - t_walk_a) if t_walk_b > t_walk_a + 1e-6 else None
    planned_speed = None
    if have_plan:
        ta, tb = float(plan["start_time"]), float(plan["start_time"]) + n_steps * float(plan["step_time"])
        xa, xb = np.interp([ta, tb], d.plan_com_t, d.plan_com_pos[:, 0])
        planned_speed = float((xb - xa) / (tb - ta))
    return {
        "final_position": final_pos.tolist(),
        "planned_final_position": None if planned_final is None else planned_final.tolist(),
        "final_position_error_m": final_error,
        "planned_distance_m": planned_distance,
        "achieved_distance_m": achieved_distance,
        "walking_speed_mps": speed,
        "planned_walking_speed_mps": planned_speed,
    }
