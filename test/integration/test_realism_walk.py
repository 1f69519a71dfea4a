"""End to end (issue #16): a 4-step walk through the nodes on the second engine.  (The walk with
the trunk state estimator as the controller's trunk state source and the nominal sensor noise on
-- the shipped yaml's defaults -- is test_walk.py's shared table 7.1 walk: its every walk
criterion and the estimator's drift are checked there, on that walk, to save a walk.)

* MuJoCo (``physics_engine:=mujoco``) with the same controller configuration (the shipped yaml:
  estimator, nominal sensor noise): the 4 steps without a fall, the final position within the
  5 cm criterion and the ZMP RMS within the 20 mm criterion (4 steps in process: 12.9 / 9.1 mm;
  12 steps through the nodes 15.4 / 10.1 mm, docs/results.md, "MuJoCo"), and the estimator's
  height error at the end within 1 mm (the estimator's ground correction: without it the
  odometry's z drifted -0.4 mm per step on MuJoCo's contacts, -1.4 mm after 4 steps; now 0.07).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
STEPS = 4
MUJOCO_ZMP_RMS_MM = 20.0  # the walk criterion
MUJOCO_DRIFT_Z_M = 1e-3  # [m] |estimator z - true z| at the end of the 4-step MuJoCo walk
MUJOCO_FINAL_ERROR_M = 0.05  # the walk criterion


def _walk(
    out: Path, domain_id: int, *params: str, timeout: float = 900
) -> tuple[subprocess.CompletedProcess[str], dict[str, Any]]:
    env = dict(os.environ)
    env["HEELTOE_DOMAIN_ID"] = str(domain_id)
    args = [a for p in params for a in ("--param", p)]
    proc = subprocess.run(
        [sys.executable, str(ROOT / "walk.py"), "--steps", str(STEPS), "--out", str(out), "--quiet",
         "--no-compare", "--no-report", *args],
        env=env, capture_output=True, text=True, timeout=timeout, cwd=ROOT,
    )
    path = (out / "latest").resolve() / "summary.json"
    assert path.is_file(), proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc, json.loads(path.read_text())


def test_mujoco_walks_four_steps(tmp_path: Path, domain_id: int) -> None:
    proc, summary = _walk(tmp_path, domain_id, "sim.physics_engine:=mujoco")
    m = summary["metrics"]
    assert summary["ok"], summary["reason"]
    assert m["steps_completed"] == STEPS, m["steps_completed"]
    assert m["final_position_error_m"] <= MUJOCO_FINAL_ERROR_M, m["final_position_error_m"]
    assert max(m["zmp_rms_x_mm"], m["zmp_rms_y_mm"]) <= MUJOCO_ZMP_RMS_MM, (m["zmp_rms_x_mm"], m["zmp_rms_y_mm"])
    est = m["estimation"]
    assert est is not None and abs(est["drift_final_xyz_m"][2]) <= MUJOCO_DRIFT_Z_M, est
