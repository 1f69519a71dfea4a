"""The acceptance criteria of a walk (brief / README) and their pass/fail from its metrics."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

# acceptance criteria (brief / README): name -> (description, threshold)
ACCEPTANCE = {
    "all_steps_without_fall": ("all planned steps completed without a fall", None),
    "final_position_within_5cm": ("final trunk position within 5 cm of the planned one", 0.05),
    "foot_pitch_within_2deg": ("heel-strike / toe-off pitch within 2° of planned", 2.0),
    "zmp_inside_support_98pct": ("measured ZMP inside the support polygon on >= 98 % of ticks", 0.98),
    "zmp_rms_20mm": ("ZMP tracking RMS <= 20 mm per axis", 20.0),
}


def acceptance(m: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Pass/fail of each acceptance criterion; ``pass`` is None when the bag cannot tell."""

    def entry(name: str, value: Any, ok: bool | None) -> dict[str, Any]:
        desc, thr = ACCEPTANCE[name]
        return {"description": desc, "value": value, "threshold": thr, "pass": ok}

    steps_ok = (not m["fell"]) and m["steps_completed"] >= m["n_steps"]
    fe = m.get("final_position_error_m")
    pe = m.get("foot_pitch_max_error_deg")
    fi = m.get("zmp_inside_fraction")
    rx, ry = m.get("zmp_rms_x_mm"), m.get("zmp_rms_y_mm")
    rms_ok = None
    if rx is not None and ry is not None and math.isfinite(rx) and math.isfinite(ry):
        rms_ok = rx <= 20.0 and ry <= 20.0
    return {
        "all_steps_without_fall": entry("all_steps_without_fall", f"{m['steps_completed']}/{m['n_steps']}", steps_ok),
        "final_position_within_5cm": entry("final_position_within_5cm", fe, None if fe is None else fe <= 0.05),
        "foot_pitch_within_2deg": entry("foot_pitch_within_2deg", pe, None if pe is None else pe <= 2.0),
        "zmp_inside_support_98pct": entry("zmp_inside_support_98pct", fi, None if fi is None else fi >= 0.98),
        "zmp_rms_20mm": entry("zmp_rms_20mm", [rx, ry], rms_ok),
    }
