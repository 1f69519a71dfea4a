"""A mistyped or unknown parameter name is refused, not silently ignored (issue 18).

* Each node process given ``-p <typo>:=value`` exits with code 2 before it does anything, its log
  naming the typo and the closest declared name; a ``--params-file`` with an unknown key the same.
* ``strict_parameters:=false`` (one file shared by several nodes) turns that into a warning: the
  node runs, without the unknown name.
* ``walk.py --param node.<typo>:=value`` exits 2 with one line on stderr, before it starts any
  node or writes a run directory.

(The summary's parameters being the nodes' own is checked on test_walk.py's shared walk.)
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")

from heeltoe_msgs_py import contract as C  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
EXIT_TIMEOUT = 60.0  # [s] wall: start-up until the refusal (the sim imports PyBullet first)
UP_TIMEOUT = 30.0

pytestmark = pytest.mark.timeout(180)

# node executable, node name, a misspelled parameter, the name it should suggest
TYPOS = {
    "sim": ("sim_node", C.NODE_SIM, "push_duraton", "push_duration"),
    "planner": ("planner_node", C.NODE_PLANNER, "step_lenght", "step_length"),
    "controller": ("controller_node", C.NODE_CONTROLLER, "zmp_feedbak_gain", "zmp_feedback_gain"),
}
# the planner's latched outputs go to names of this module only (nothing reaches other tests' nodes)
PRIVATE = "/heeltoe_test_strict_parameters"
PLANNER_REMAPS = [
    a
    for spec in (C.TOPIC_PLAN_JOINT_TRAJECTORY, C.TOPIC_PLAN_ZMP, C.TOPIC_PLAN_COM, C.TOPIC_PLAN_FOOTSTEPS)
    for a in ("-r", f"{spec.name}:={PRIVATE}{spec.name}")
]


def _refused(proc: Any, node_name: str, typo: str, suggestion: str) -> None:
    code = proc.wait(EXIT_TIMEOUT)
    log = proc.tail(40)
    assert code == 2, f"{node_name} exit code {code} (expected 2: refused {typo}):\n{log}"
    line = f"{node_name} has no parameter '{typo}'; did you mean '{suggestion}'?"
    assert line in log, log


@pytest.mark.parametrize("key", list(TYPOS))
def test_node_refuses_a_misspelled_name_on_the_command_line(key: str, nodes: Any) -> None:
    """``-p <typo>:=value``: the node exits 2, its log naming the typo and the closest name."""
    exe, node_name, typo, suggestion = TYPOS[key]
    proc = nodes.start(exe, params={typo: 0.5}, extra_args=PLANNER_REMAPS if key == "planner" else ())
    _refused(proc, node_name, typo, suggestion)


def test_node_refuses_an_unknown_key_in_a_parameter_file(nodes: Any, tmp_path: Path) -> None:
    """A ``--params-file`` with an unknown key for this node: exit 2, the key named."""
    f = tmp_path / "controller.yaml"
    f.write_text(f"{C.NODE_CONTROLLER}:\n  ros__parameters:\n    rate_hz: 200.0\n    ankle_dampin: 1000.0\n")
    proc = nodes.start("controller_node", params={"use_sim_time": False}, params_files=[f])
    _refused(proc, C.NODE_CONTROLLER, "ankle_dampin", "ankle_damping")


def test_strict_parameters_false_only_warns(nodes: Any, probe: Any, tmp_path: Path) -> None:
    """One file shared by all nodes (``/**``) with another node's parameter: with
    ``strict_parameters:=false`` the planner runs on (warning logged), the name not among its
    parameters, strict_parameters reading back false."""
    f = tmp_path / "shared.yaml"
    f.write_text("/**:\n  ros__parameters:\n    use_sim_time: false\n    n_steps: 4\n    stand_height: 0.55\n")
    proc = nodes.start("planner_node", params={"strict_parameters": False}, params_files=[f], extra_args=PLANNER_REMAPS)
    probe.wait_for_publishers(f"{PRIVATE}{C.TOPIC_PLAN_JOINT_TRAJECTORY.name}", timeout=UP_TIMEOUT)
    params = probe.all_parameters(C.NODE_PLANNER, timeout=UP_TIMEOUT)
    assert params["strict_parameters"] is False and params["n_steps"] == 4 and "stand_height" not in params
    assert proc.alive(), proc.tail(30)
    assert proc.stop(timeout=5.0) == 0
    log = proc.tail(60)
    assert f"{C.NODE_PLANNER} has no parameter 'stand_height'" in log and "ignored: strict_parameters is false" in log, log


def test_walk_py_refuses_a_misspelled_param_before_starting_anything(tmp_path: Path, domain_id: int) -> None:
    """``walk.py --param sim.<typo>:=value``: exit code 2, one line on stderr naming the closest
    name, no run directory (nothing was started)."""
    env = dict(os.environ, HEELTOE_DOMAIN_ID=str(domain_id))
    out = tmp_path / "runs"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "walk.py"), "--out", str(out), "--quiet", "--param", "sim.push_duraton:=0.2"],
        env=env, capture_output=True, text=True, timeout=120, cwd=ROOT,
    )
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert proc.stderr.splitlines() == ["sim has no parameter 'push_duraton'; did you mean 'push_duration'?"], proc.stderr
    assert not out.exists(), list(out.iterdir())
