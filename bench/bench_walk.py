"""Walk benchmark: the lockstep table 7.1 walk through the three node processes (walk.py).

Figures: walk.real_time_factor (walk sim time / wall time while walking), walk.wall_s (the whole
walk.py run: start-up, walk, shut-down, analysis), walk.sim_s, walk.completed (1/0),
walk.final_position_error_m, walk.zmp_rms_x_mm / _y_mm, and the controller's tick timing during
the walk (walk.controller_tick_us_p50 / _p99, from its /diagnostics).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run() -> dict[str, float]:
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, str(ROOT / "walk.py"), "--no-compare", "--no-gif", "--quiet", "--out", tmp],
            capture_output=True, text=True, timeout=900, cwd=ROOT, env=dict(os.environ),
        )
        out["walk.wall_s"] = round(time.perf_counter() - t0, 2)
        summary = json.loads(((Path(tmp) / "latest").resolve() / "summary.json").read_text())
    w = summary["walks"]["heel_toe"]
    m = w.get("metrics", {})
    out["walk.completed"] = 1.0 if summary.get("ok") else 0.0
    out["walk.sim_s"] = float(w["sim_s"])
    rtf = m.get("real_time_factor")
    out["walk.real_time_factor"] = round(float(rtf), 3) if rtf is not None else float("nan")
    for key in ("final_position_error_m", "zmp_rms_x_mm", "zmp_rms_y_mm", "zmp_inside_fraction", "energy_j"):
        if m.get(key) is not None:
            out[f"walk.{key}"] = round(float(m[key]), 4)
    diag = w.get("controller_diagnostics", {})
    for key in ("tick_us_p50", "tick_us_p99", "missed_ticks"):
        try:
            out[f"walk.controller_{key}"] = float(diag[key])
        except (KeyError, ValueError):
            pass
    if proc.returncode != 0:
        print(f"walk.py: {proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else proc.stderr[-300:]}")
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
