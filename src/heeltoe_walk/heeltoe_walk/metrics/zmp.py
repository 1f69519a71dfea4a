"""ZMP figures of a walk: tracking of the controller's reference (``zmp_measured`` vs
``zmp_reference`` matched by stamp, RMS and max per axis [mm]) and the share of ticks with the
measured ZMP inside the actual support polygon (within ``POLYGON_TOLERANCE_M``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from heeltoe_walk.metrics.sampling import nearest_index
from heeltoe_walk.metrics.support import SupportTicks
from heeltoe_walk.metrics.thresholds import POLYGON_TOLERANCE_M
from heeltoe_walk.metrics.walk_data import WalkData

MATCH_S = 5e-4  # a reference this close to a measured tick is its reference [s]


def tracking_error(d: WalkData, ticks: SupportTicks) -> np.ndarray:
    """(N, 2) measured - reference ZMP [m] at the ticks that have a reference with their stamp."""
    if not (d.zmp_ref_t.size and ticks.t.size):
        return np.zeros((0, 2))
    ir = nearest_index(d.zmp_ref_t, ticks.t)
    matched = np.abs(d.zmp_ref_t[ir] - ticks.t) <= MATCH_S
    return ticks.zmp_xy[matched] - d.zmp_ref[ir[matched], :2]


def zmp_metrics(zmp_err: np.ndarray, ticks: SupportTicks) -> dict[str, Any]:
    """The ``zmp_*`` metrics from the tracking error and the support-polygon margins."""
    margins = ticks.margin
    n_ticks = int(len(ticks.t))
    inside_frac = float(np.mean(margins <= POLYGON_TOLERANCE_M)) if n_ticks else None
    rms = np.sqrt(np.mean(zmp_err**2, axis=0)) * 1e3 if len(zmp_err) else np.array([np.nan, np.nan])
    mx = np.max(np.abs(zmp_err), axis=0) * 1e3 if len(zmp_err) else np.array([np.nan, np.nan])
    return {
        "zmp_rms_x_mm": float(rms[0]),
        "zmp_rms_y_mm": float(rms[1]),
        "zmp_max_error_x_mm": float(mx[0]),
        "zmp_max_error_y_mm": float(mx[1]),
        "zmp_matched_ticks": int(len(zmp_err)),
        "zmp_inside_fraction": inside_frac,
        "zmp_ticks": n_ticks,
        "zmp_max_outside_mm": float(margins.max() * 1e3) if n_ticks and np.isfinite(margins.max()) else None,
    }
