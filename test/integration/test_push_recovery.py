"""Push recovery by stepping (issue #15), end to end through walk.py, in lockstep.

A 29 N s push to the right (0.36 m/s on 80 kg) at mid single support of step 2 (t = 5.15 s,
right foot in stance) of the 4-step table 7.1 walk: without step adjustment the robot falls
(node runs with the estimator's ground correction: 27.5 N s survived, 28.7 fell; with it 29 survived twice, 30
survived, 32.5 fell), with it the controller asks for a moved footstep
(``/heeltoe_controller/step_request``), the planner re-publishes the plan with footstep 3 (the
right foot) moved outwards, the controller splices it in at DS_2 (t = 2.6 s of plan time), and
the walk ends at its goal.

A 27.5 N s push forward (0.34 m/s) at the same instant: without step adjustment the robot falls
(the quick push map: 18.75 N s survived; in process test_push_recovery_inprocess.py), with it it
walks on to its goal (in process 20-30 N s fall without and are survived with, except 25 N s,
which falls with too: the outcome near a limit is chaotic).  What saves it is not a moved
footstep (the monitor's one request, in SS_3, is for the walk's closing footstep and is refused)
but the rate-limited swing-correction fade
that comes with step adjustment (``swing_fade_max_rate``): the push tilts the robot ~8 deg
forward about the stance toe, the swing foot lands under the tilted trunk, and the 0.4 s fade
used to snap it upright into a backward fall over the new stance heel.

Not timing-bound: the push is tick-exact, the request is sent at ~2.24 s of plan time for a
splice at 2.6 s (0.36 s of sim time ahead; planning takes ~0.15 s wall and lockstep sim time
runs at most at the speed the machine gives the controller, so a slower machine slows both).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PUSH = "5.15:0,-290"  # base_link axes: 290 N to the right for 0.1 s = 29 N s
PUSH_FORWARD = "5.15:275,0"  # 275 N forward for 0.1 s = 27.5 N s
GOAL_TOLERANCE = 0.10  # [m] the acceptance


def _walk(out: Path, domain_id: int, *extra: str, push: str = PUSH) -> tuple[subprocess.CompletedProcess[str], dict, Path]:
    env = dict(os.environ)
    env["HEELTOE_DOMAIN_ID"] = str(domain_id)
    proc = subprocess.run(
        [sys.executable, str(ROOT / "walk.py"), "--steps", "4", "--out", str(out), "--quiet", "--no-compare",
         "--no-report", "--push", push, *extra],
        env=env, capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    run_dir = (out / "latest").resolve()
    path = run_dir / "summary.json"
    assert path.is_file(), proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc, json.loads(path.read_text())["walks"]["heel_toe"], run_dir


@pytest.fixture(scope="module")
def with_adjustment(tmp_path_factory: pytest.TempPathFactory, domain_id: int):
    return _walk(tmp_path_factory.mktemp("on"), domain_id)


def test_the_push_is_survived_by_a_recovery_step(with_adjustment) -> None:
    proc, walk, run_dir = with_adjustment
    assert walk["ok"], f"{walk['reason']}\n{proc.stdout[-2000:]}"
    assert walk["final_state"] == "DONE"
    diag = walk["controller_diagnostics"]
    assert int(diag["step_requests"]) >= 1 and int(diag["plan_updates_applied"]) >= 1, diag
    # the adjusted footstep in the re-published plan: footstep 3 (right) moved outwards (planned y = -0.115)
    log = (run_dir / "logs" / "heeltoe_planner.log").read_text()
    moves = re.findall(r"recovery step: plan \d+ moves footstep 3 \(r_\) to \(([-\d.]+), ([-\d.]+)\) m", log)
    assert moves, log[-3000:]
    x, y = map(float, moves[-1])
    assert x == pytest.approx(1.8, abs=0.05) and y < -0.115 - 0.05
    assert walk["metrics"]["final_position_error_m"] < GOAL_TOLERANCE


def test_without_step_adjustment_the_same_push_falls(tmp_path: Path, domain_id: int) -> None:
    proc, walk, _ = _walk(tmp_path, domain_id, "--no-record", "--param", "controller.step_adjustment:=false")
    assert not walk["ok"] and "fell" in walk["reason"], walk["reason"]
    assert int(walk["controller_diagnostics"]["step_requests"]) == 0


def test_a_forward_push_is_survived_with_step_adjustment(tmp_path: Path, domain_id: int) -> None:
    proc, walk, _ = _walk(tmp_path, domain_id, push=PUSH_FORWARD)
    assert walk["ok"], f"{walk['reason']}\n{proc.stdout[-2000:]}"
    assert walk["final_state"] == "DONE"
    assert walk["metrics"]["final_position_error_m"] < GOAL_TOLERANCE
