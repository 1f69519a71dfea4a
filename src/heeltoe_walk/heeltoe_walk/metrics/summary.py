"""Metrics for people and files: JSON-safe values, the terminal summary, table rows."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np


def json_safe(value: Any) -> Any:
    """JSON-safe: numpy scalars to Python, NaN/inf to None, recursively."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return [json_safe(v) for v in value.tolist()]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    return value


def summarise(metrics: Mapping[str, Any]) -> str:
    """A few lines for the terminal."""
    acc = metrics.get("acceptance", {})
    lines = [
        f"completed: {metrics['completed']}  steps {metrics['steps_completed']}/{metrics['n_steps']}"
        + (f"  FELL at {metrics['fall_time_s']:.2f} s" if metrics.get("fell") and metrics.get("fall_time_s") is not None else ""),
    ]

    def f(v: Any, fmt: str) -> str:
        return "n/a" if v is None else format(v, fmt)

    lines.append(
        f"distance {f(metrics['achieved_distance_m'], '.3f')} m (planned {f(metrics['planned_distance_m'], '.3f')}), "
        f"final error {f(metrics['final_position_error_m'], '.3f')} m, speed {f(metrics['walking_speed_mps'], '.3f')} m/s"
    )
    lines.append(
        f"ZMP RMS x {f(metrics['zmp_rms_x_mm'], '.1f')} mm, y {f(metrics['zmp_rms_y_mm'], '.1f')} mm; "
        f"inside support {f(None if metrics['zmp_inside_fraction'] is None else 100 * metrics['zmp_inside_fraction'], '.1f')} %"
    )
    lines.append(
        f"energy {f(metrics['energy_j'], '.1f')} J, peak knee torque {f(metrics['peak_knee_torque_nm'], '.1f')} N m, "
        f"RTF {f(metrics['real_time_factor'], '.2f')}"
    )
    for _name, e in acc.items():
        mark = {True: "PASS", False: "FAIL", None: "n/a "}[e["pass"]]
        lines.append(f"  [{mark}] {e['description']}")
    return "\n".join(lines)


def iter_metric_rows(metrics: Mapping[str, Any]) -> Iterable[tuple[str, Any, str]]:
    """(label, value, unit) rows for tables (pairs "actual (planned)" as preformatted text)."""

    def pair(a: str, b: str, fmt: str = ".2f") -> str:
        va, vb = metrics.get(a), metrics.get(b)
        return f"{'n/a' if va is None else format(va, fmt)} ({'n/a' if vb is None else format(vb, fmt)})"

    inside = metrics.get("zmp_inside_fraction")
    return [
        ("completed (no fall)", metrics.get("completed"), ""),
        ("steps completed", f"{metrics.get('steps_completed')}/{metrics.get('n_steps')}", ""),
        ("touchdowns (ground truth)", metrics.get("touchdowns"), ""),
        ("fall time", metrics.get("fall_time_s"), "s"),
        ("achieved distance (planned)", pair("achieved_distance_m", "planned_distance_m", ".3f"), "m"),
        ("final position error", metrics.get("final_position_error_m"), "m"),
        ("walking speed (planned)", pair("walking_speed_mps", "planned_walking_speed_mps", ".3f"), "m/s"),
        ("ZMP RMS x", metrics.get("zmp_rms_x_mm"), "mm"),
        ("ZMP RMS y", metrics.get("zmp_rms_y_mm"), "mm"),
        ("ZMP max error x / y", f"{metrics.get('zmp_max_error_x_mm')} / {metrics.get('zmp_max_error_y_mm')}"
         if metrics.get("zmp_max_error_x_mm") is None else
         f"{metrics['zmp_max_error_x_mm']:.1f} / {metrics['zmp_max_error_y_mm']:.1f}", "mm"),
        ("ZMP inside support polygon", None if inside is None else round(100.0 * inside, 2), "%"),
        ("ZMP max distance outside", metrics.get("zmp_max_outside_mm"), "mm"),
        ("toe-off pitch max (planned)", pair("toe_off_max_deg", "toe_off_planned_max_deg"), "deg"),
        ("heel-strike pitch max (planned)", pair("heel_strike_max_deg", "heel_strike_planned_max_deg"), "deg"),
        ("foot pitch max error", metrics.get("foot_pitch_max_error_deg"), "deg"),
        ("energy", metrics.get("energy_j"), "J"),
        ("peak knee torque", metrics.get("peak_knee_torque_nm"), "N m"),
        ("knee angle min / max", f"{metrics.get('knee_angle_min_deg')} / {metrics.get('knee_angle_max_deg')}"
         if metrics.get("knee_angle_min_deg") is None else
         f"{metrics['knee_angle_min_deg']:.1f} / {metrics['knee_angle_max_deg']:.1f}", "deg"),
        ("knee angle range", metrics.get("knee_angle_range_deg"), "deg"),
        ("max trunk tilt", metrics.get("max_trunk_tilt_deg"), "deg"),
        ("min trunk height", metrics.get("min_trunk_height_m"), "m"),
        ("real-time factor", metrics.get("real_time_factor"), ""),
    ]
