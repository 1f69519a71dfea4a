"""End to end (issue #14 foundation): `walk.py --goal` walks to a pose through the three node processes.

One short module-scoped walk (goal 0.25 m ahead turned by 0.4 rad: 4 steps, forward, sideways
and turning at once) through `/goal_pose` -> planner footstep plan -> controller -> sim, in
lockstep and headless, shared by the assertions below (the issue's acceptance figures).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
GOAL = (0.25, 0.0, 0.4)


@pytest.fixture(scope="module")
def goal_run(tmp_path_factory: pytest.TempPathFactory, domain_id: int) -> tuple[subprocess.CompletedProcess[str], Path]:
    out = tmp_path_factory.mktemp("goal_runs")
    env = dict(os.environ)
    env["HEELTOE_DOMAIN_ID"] = str(domain_id)
    proc = subprocess.run(
        [sys.executable, str(ROOT / "walk.py"), "--goal", ",".join(str(v) for v in GOAL), "--out", str(out),
         "--quiet", "--no-report"],
        env=env, capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    return proc, (out / "latest").resolve()


@pytest.fixture(scope="module")
def metrics(goal_run: tuple[subprocess.CompletedProcess[str], Path]) -> dict[str, Any]:
    proc, run_dir = goal_run
    path = run_dir / "summary.json"
    assert path.is_file(), proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(path.read_text())["metrics"]


def test_walk_succeeds_without_a_fall(goal_run: tuple[subprocess.CompletedProcess[str], Path], metrics: dict[str, Any]) -> None:
    proc, _ = goal_run
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert not metrics["fell"]
    assert metrics["steps_completed"] >= metrics["n_steps"] == 4


def test_ends_at_the_goal(goal_run: tuple[subprocess.CompletedProcess[str], Path]) -> None:
    """Final base_link within 5 cm and 5° of the goal (odometry's last sample)."""
    from heeltoe_walk.bag import read_bag_any

    _, run_dir = goal_run
    m = read_bag_any(run_dir / "walk.mcap", topics=["/heeltoe_sim/odom"])["/heeltoe_sim/odom"][-1][1]
    p, q = m.pose.pose.position, m.pose.pose.orientation
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    assert math.hypot(p.x - GOAL[0], p.y - GOAL[1]) < 0.05
    assert abs(math.degrees(math.remainder(yaw - GOAL[2], 2 * math.pi))) < 5.0


def test_zmp_and_feet(metrics: dict[str, Any]) -> None:
    """ZMP inside the actual support polygon >= 98 % of ticks, RMS <= 25 mm per axis, heel strike /
    toe-off within 2° of plan."""
    assert metrics["zmp_inside_fraction"] >= 0.98
    assert metrics["zmp_rms_x_mm"] <= 25.0 and metrics["zmp_rms_y_mm"] <= 25.0
    assert metrics["foot_pitch_max_error_deg"] is None or metrics["foot_pitch_max_error_deg"] <= 2.0
