"""The controller's state estimate against the simulator's ground truth."""

from __future__ import annotations

from typing import Any

import numpy as np

from heeltoe_walk.metrics.sampling import nearest_index
from heeltoe_walk.metrics.walk_data import WalkData


def estimation_error(d: WalkData, t0: float, t_end: float) -> dict[str, Any] | None:
    """The controller's trunk estimate (``/heeltoe_controller/odom``) against the ground truth
    over the walk [t0, t_end]: position drift (|Δp| at the end, its max), orientation RMS [deg]."""
    if d.est_t.size == 0 or d.odom_t.size == 0:
        return None
    m = (d.est_t >= t0 - 1e-9) & (d.est_t <= t_end + 1e-9)
    if not m.any():
        return None
    io = nearest_index(d.odom_t, d.est_t[m])
    dp = d.est_pos[m] - d.base_pos[io]
    qa, qb = d.est_quat[m], d.base_quat[io]
    dot = np.clip(np.abs(np.sum(qa * qb, axis=1)), 0.0, 1.0)
    ang = 2.0 * np.arccos(dot)
    norm = np.linalg.norm(dp, axis=1)
    return {
        "drift_final_m": float(norm[-1]),
        "drift_final_xyz_m": dp[-1].tolist(),
        "drift_max_m": float(norm.max()),
        "orientation_rms_deg": float(np.degrees(np.sqrt(np.mean(ang**2)))),
        "samples": int(m.sum()),
    }
