"""Joint effort over the walk window: energy ``E = Σ_k Σ_j |τ_j q̇_j| Δt_k`` [J] (positive and
negative work both cost), peak knee torque ``max |τ_knee|`` [N m], knee angle range [deg]."""

from __future__ import annotations

from typing import Any

import numpy as np

from heeltoe_msgs_py.contract import JOINT_NAMES, SIDES
from heeltoe_walk.metrics.walk_data import WalkData


def effort(d: WalkData, t0: float, t_end: float) -> dict[str, Any]:
    """``energy_j`` and the knee figures over the joint-state samples in [t0, t_end]."""
    w = (d.js_t >= t0 - 1e-9) & (d.js_t <= t_end + 1e-9)
    dt = np.diff(d.js_t, prepend=d.js_t[0])
    power = np.abs(d.tau * d.dq).sum(axis=1)
    energy = float(np.sum(power[w] * dt[w]))
    knees = [JOINT_NAMES.index(f"{s}knee") for s in SIDES]
    kq = d.q[w][:, knees] if w.any() else np.zeros((0, 2))
    ktau = d.tau[w][:, knees] if w.any() else np.zeros((0, 2))
    knee: dict[str, Any] = {
        "peak_torque_nm": float(np.max(np.abs(ktau))) if ktau.size else None,
        "min_deg": float(np.degrees(kq.min())) if kq.size else None,
        "max_deg": float(np.degrees(kq.max())) if kq.size else None,
    }
    knee["range_deg"] = knee["max_deg"] - knee["min_deg"] if kq.size else None
    return {
        "energy_j": energy,
        "peak_knee_torque_nm": knee["peak_torque_nm"],
        "knee_angle_min_deg": knee["min_deg"],
        "knee_angle_max_deg": knee["max_deg"],
        "knee_angle_range_deg": knee["range_deg"],
    }
