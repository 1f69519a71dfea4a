"""End to end (issue #16): 4-step walks through the nodes without ground truth in the loop and on
the second engine.  One walk per fixture, shared by its assertions.

* the trunk state estimator as the controller's trunk state source with the nominal sensor
  noise on: every walk criterion of the acceptance table, and the estimator's drift against the
  ground truth over the walk within the bounds below (measured with absolute anchors: 2.8 mm at
  the end, 3.0 mm max, orientation RMS 0.06 deg; 12 steps with the incremental odometry: docs/results.md, "Realism");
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

import pytest

ROOT = Path(__file__).resolve().parents[2]
STEPS = 4
DRIFT_FINAL_M = 0.01  # [m] estimator position error at the end of the 4-step walk
DRIFT_MAX_M = 0.015  # [m] at any tick of the walk
ORIENTATION_RMS_DEG = 0.3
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


@pytest.fixture(scope="module")
def estimator_walk(tmp_path_factory: pytest.TempPathFactory, domain_id: int) -> dict[str, Any]:
    _, summary = _walk(tmp_path_factory.mktemp("estimator"), domain_id,
                       "sim.sensor_profile:=nominal", "controller.trunk_state_source:=estimator")
    return summary


def test_estimator_with_nominal_noise_meets_every_walk_criterion(estimator_walk) -> None:
    assert estimator_walk["ok"], estimator_walk["reason"]
    failed = {k: v for k, v in estimator_walk["metrics"]["acceptance"].items() if not v["pass"]}
    assert not failed, failed


def test_estimator_drift_over_the_walk_is_bounded(estimator_walk) -> None:
    est = estimator_walk["metrics"]["estimation"]
    assert est is not None and est["samples"] > 100, est
    assert est["drift_final_m"] <= DRIFT_FINAL_M, est
    assert est["drift_max_m"] <= DRIFT_MAX_M, est
    assert est["orientation_rms_deg"] <= ORIENTATION_RMS_DEG, est


def test_mujoco_walks_four_steps(tmp_path: Path, domain_id: int) -> None:
    proc, summary = _walk(tmp_path, domain_id, "sim.physics_engine:=mujoco")
    m = summary["metrics"]
    assert summary["ok"], summary["reason"]
    assert m["steps_completed"] == STEPS, m["steps_completed"]
    assert m["final_position_error_m"] <= MUJOCO_FINAL_ERROR_M, m["final_position_error_m"]
    assert max(m["zmp_rms_x_mm"], m["zmp_rms_y_mm"]) <= MUJOCO_ZMP_RMS_MM, (m["zmp_rms_x_mm"], m["zmp_rms_y_mm"])
    est = m["estimation"]
    assert est is not None and abs(est["drift_final_xyz_m"][2]) <= MUJOCO_DRIFT_Z_M, est
