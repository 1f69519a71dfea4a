"""Walk benchmark: the lockstep table 7.1 walk through the three node processes (walk.py).

Figures: walk.real_time_factor (walk sim time / wall time while walking), walk.wall_s (the whole
walk.py run: start-up, walk, shut-down, analysis), walk.sim_s, walk.completed (1/0),
walk.final_position_error_m, walk.zmp_rms_x_mm / _y_mm, and the controller's tick timing during
the walk (walk.controller_tick_us_p50 / _p99, from its /diagnostics); :func:`derive` the per-tick
time budget (``budget.*``) from these and the sim benchmark's figures.
"""

from __future__ import annotations

import json
import math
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
    # the recorder's share: the same walk once more without it; both rates over walk.py's whole
    # run_walk (start-up included, which the difference cancels but for the recorder's own)
    if summary.get("real_time_factor"):
        out["walk.overall_real_time_factor"] = round(float(summary["real_time_factor"]), 4)
        with tempfile.TemporaryDirectory() as tmp:
            subprocess.run(
                [sys.executable, str(ROOT / "walk.py"), "--no-record", "--quiet", "--out", tmp],
                capture_output=True, text=True, timeout=900, cwd=ROOT, env=dict(os.environ),
            )
            bare = json.loads(((Path(tmp) / "latest").resolve() / "summary.json").read_text())
        if bare.get("ok") and bare.get("real_time_factor"):
            out["walk.overall_real_time_factor_no_record"] = round(float(bare["real_time_factor"]), 4)
    return out


def derive(res: dict[str, object]) -> dict[str, float]:
    """The walk's per-tick time budget [ms] (``budget.*``), from figures measured in separate
    runs (this one's, else the stored ``bench/results.json``), so approximate:

    * ``budget.tick_ms``: wall time of one 5 ms control tick of the walk, T / ``walk.real_time_factor``;
    * ``budget.physics_ms``: its 5 physics steps, PyBullet alone (``sim.stepsimulation_per_s``);
    * ``budget.sim_sensors_ms``: the backend's F/T sums, IMU, odometry (``sim.physics_steps_per_s``
      minus physics);
    * ``budget.publish_dds_ms``: the sim node's messages out, DDS both ways and a trivial answer
      (``sim.lockstep_ticks_per_s_ros`` vs ``_inprocess``);
    * ``budget.controller_tick_ms``: the controller's tick inside the node (``walk.controller_tick_us_p50``);
    * ``budget.recorder_ms``: what the recorder adds to a tick (the walk with and without it,
      ``walk.overall_real_time_factor`` / ``_no_record``, both over walk.py's whole run: an upper
      bound, the recorder's start and drain included);
    * ``budget.other_ms``: the rest -- the controller node's message handling, the recorder, the
      walk's moving servo references, two cores shared by four processes.
    """
    def f(key: str) -> float:
        v = res[key]
        assert isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0, (key, v)
        return float(v)

    period_ms = 5.0
    tick = period_ms / f("walk.real_time_factor")
    physics = 5e3 / f("sim.stepsimulation_per_s")
    sensors = max(0.0, 5e3 / f("sim.physics_steps_per_s") - physics)
    dds = max(0.0, 1e3 / f("sim.lockstep_ticks_per_s_ros") - 1e3 / f("sim.lockstep_ticks_per_s_inprocess"))
    ctrl = f("walk.controller_tick_us_p50") / 1e3
    rec = {}
    if "walk.overall_real_time_factor_no_record" in res:
        recorder = period_ms / f("walk.overall_real_time_factor") - period_ms / f("walk.overall_real_time_factor_no_record")
        rec = {"budget.recorder_ms": round(recorder, 3)}
    return rec | {
        "budget.tick_ms": round(tick, 3),
        "budget.physics_ms": round(physics, 3),
        "budget.sim_sensors_ms": round(sensors, 3),
        "budget.publish_dds_ms": round(dds, 3),
        "budget.controller_tick_ms": round(ctrl, 3),
        "budget.other_ms": round(tick - physics - sensors - dds - ctrl, 3),
    }


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
