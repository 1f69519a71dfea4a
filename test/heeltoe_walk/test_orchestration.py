"""heeltoe_walk's ROS-free parts: the command-line value parsers, the couplings walk.py keeps,
the comparison walks it adds, the run directory and the progress line (no node, no DDS)."""

from __future__ import annotations

import argparse
import ast
from pathlib import Path

import pytest

from heeltoe_walk import constants
from heeltoe_walk.arguments import (
    parse_cmd_vel,
    parse_garbage_at,
    parse_goal,
    parse_goal_at,
    parse_param_at,
    parse_params,
    parse_prefix,
    parse_push,
    parse_value,
)
from heeltoe_walk.parameters import effective_parameters, load_yaml_params
from heeltoe_walk.progress import Progress
from heeltoe_walk.session import comparison_variants, make_run_dir

ROOT = Path(__file__).resolve().parents[2]


def _args(**kw: object) -> argparse.Namespace:
    base = dict(realtime=False, gui=False, cmd_vel=None, goal=None, param_at=None, goal_at=None, no_record=False,
                no_compare=False, profile=None)
    base.update(kw)
    return argparse.Namespace(**base)


def test_values_and_params_parse_as_walk_py_documents() -> None:
    assert parse_value("true") is True and parse_value("3") == 3 and parse_value("0.5") == 0.5 and parse_value("x") == "x"
    assert parse_params(["planner.step_length:=0.5", "heeltoe_controller.zmp_feedback:=false"]) == {
        "sim": {}, "planner": {"step_length": 0.5}, "controller": {"zmp_feedback": False}}
    with pytest.raises(SystemExit, match="unknown node 'robot'"):
        parse_params(["robot.x:=1"])
    with pytest.raises(SystemExit, match="node.name:=value"):
        parse_params(["step_length=0.5"])


def test_schedules_parse_and_bad_text_is_named() -> None:
    assert parse_push("5.5:60,0") == (5.5, 60.0, 0.0)
    assert parse_cmd_vel("1:0.2,0,0.1") == (1.0, 0.2, 0.0, 0.1)
    assert parse_param_at("4.5:planner.step_length:=0.45") == (4.5, "planner", "step_length", 0.45)
    assert parse_goal("1,0.5,0.3") == (1.0, 0.5, 0.3)
    assert parse_goal_at("2:1,0,0") == (2.0, 1.0, 0.0, 0.0)
    assert parse_garbage_at("3.5") == 3.5
    assert parse_prefix("sim=ip netns exec A") == ("sim", "ip netns exec A")
    with pytest.raises(SystemExit, match="'-1:60,0'"):
        parse_push("-1:60,0")
    for parser, text, flag in ((parse_cmd_vel, "1:nan,0,0", "--cmd-vel"), (parse_goal, "1,2", "--goal"),
                               (parse_goal_at, "-1:1,0,0", "--goal-at"), (parse_garbage_at, "inf", "--garbage-at"),
                               (parse_param_at, "x:planner.a:=1", "--param-at"), (parse_prefix, "arm=cmd", "--node-prefix")):
        with pytest.raises(argparse.ArgumentTypeError, match=flag):
            parser(text)


def test_couplings_follow_the_nodes_and_never_override_an_explicit_value() -> None:
    """The sim's rate and stand height follow the controller and the planner, the controller starts
    itself at SETTLE_S; an explicit override wins; --cmd-vel / --goal start the planner without a plan."""
    params: dict = {"sim": {}, "planner": {"trunk_height": 0.5}, "controller": {}}
    eff = effective_parameters(_args(), params)
    _, node_name, yaml_path = constants.NODES["controller"]
    ctrl_yaml = load_yaml_params(yaml_path, node_name)
    assert params["sim"]["stand_height"] == 0.5 and eff["sim"]["stand_height"] == 0.5
    assert params["sim"]["control_rate_hz"] == float(ctrl_yaml.get("rate_hz", 200.0))
    assert params["controller"] == {"start_delay": constants.SETTLE_S, "autostart": True}
    assert "initial_plan" not in params["planner"]
    params = {"sim": {}, "planner": {}, "controller": {"start_delay": 1.0}}
    eff = effective_parameters(_args(realtime=True, goal=(1.0, 0.0, 0.0)), params)
    assert eff["controller"]["start_delay"] == 1.0 and params["sim"]["lockstep"] is False
    assert params["planner"]["initial_plan"] is False


def test_comparison_walks_only_for_a_recorded_fixed_walk() -> None:
    params: dict = {"sim": {}, "planner": {}, "controller": {"zmp_feedback": False}}
    assert set(comparison_variants(_args(), params)) == {"zmp_feedback_on", "flat_foot", "thesis_pure"}
    assert set(comparison_variants(_args(profile="thesis"), {})) == {"no_zmp_feedback", "flat_foot"}
    for kw in ({"no_record": True}, {"no_compare": True}, {"goal": (1.0, 0.0, 0.0)}, {"cmd_vel": [(0.0, 0.1, 0.0, 0.0)]},
               {"param_at": [(1.0, "planner", "step_length", 0.5)]}, {"goal_at": [(1.0, 1.0, 0.0, 0.0)]}):
        assert comparison_variants(_args(**kw), {}) == {}, kw


def test_run_dirs_are_new_and_latest_points_at_the_newest(tmp_path: Path) -> None:
    a, b = make_run_dir(tmp_path), make_run_dir(tmp_path)
    assert a != b and a.is_dir() and b.is_dir()
    assert (tmp_path / "latest").resolve() == b


def test_progress_counts_steps_from_the_walk_start() -> None:
    p = Progress("x", 14.5, 12, 0.7, 1.0, quiet=True)
    assert [p.step_of(t) for t in (0.0, 0.69, 0.7, 1.7, 100.0)] == [0, 0, 1, 2, 12]


def test_walk_py_is_a_short_cli_over_the_package() -> None:
    """walk.py holds the argument parser and a call (issue #12): no function but main/build_parser,
    and its public names are heeltoe_walk's (one settle time)."""
    tree = ast.parse((ROOT / "walk.py").read_text())
    funcs = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert funcs == {"build_parser", "main"}
    assert not [n for n in tree.body if isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "SETTLE_S" for t in n.targets)]


def test_the_nodes_whose_shutdown_watchdog_fired_are_named(tmp_path: Path) -> None:
    """finish.shutdown_watchdog_nodes reads each node's log for base_node's watchdog line."""
    from types import SimpleNamespace

    from heeltoe_msgs_py.base_node import SHUTDOWN_WATCHDOG_MARK
    from heeltoe_walk.ros.finish import shutdown_watchdog_nodes

    (tmp_path / "a.log").write_text("[INFO] ready\n")
    (tmp_path / "b.log").write_text(f"[b] {SHUTDOWN_WATCHDOG_MARK} 4.0 s: thread stacks follow\n")
    procs = [SimpleNamespace(name=n, log_path=tmp_path / f"{n}.log") for n in ("a", "b", "missing")]
    assert shutdown_watchdog_nodes(procs) == ["b"]
