"""Parameter names: the closest declared names of a typo, the names each node declares (read from
its own declarations), and walk.py's up-front refusal of a name no node declares."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from heeltoe_msgs_py.parameter_names import (
    COMMON_PARAMETERS,
    ROS_PARAMETERS,
    DeclarationRecorder,
    closest_names,
    declared_names,
    unknown_parameter_reason,
)


@pytest.fixture(scope="module")
def walk() -> SimpleNamespace:
    """walk.py's parameter checks, from heeltoe_walk (walk.py re-exports them)."""
    from heeltoe_walk import arguments, parameters

    return SimpleNamespace(declared_parameter_names=parameters.declared_parameter_names,
                           parse_params=arguments.parse_params, unknown_parameters=parameters.unknown_parameters)


@pytest.fixture(scope="module")
def declared(walk: SimpleNamespace) -> dict[str, tuple[str, ...]]:
    return walk.declared_parameter_names()


def test_closest_name_of_a_typo_is_the_intended_one() -> None:
    """A one- or two-letter typo's closest declared name is the intended one, alone."""
    names = ("zmp_feedback", "zmp_feedback_gain", "zmp_edge_margin", "rate_hz", "physics_engine", "physics_rate_hz")
    assert closest_names("zmp_feedbak_gain", names) == ["zmp_feedback_gain"]
    assert closest_names("physics_engin", names) == ["physics_engine"]
    assert closest_names("rate", names) == ["rate_hz"]
    assert closest_names("completely_different", names) == []


def test_reason_is_one_line_naming_node_name_and_suggestion() -> None:
    """The reason is the issue's one line: "<node> has no parameter '<typo>'; did you mean '<name>'?"."""
    reason = unknown_parameter_reason("sim", "physics_engin", ("physics_engine", "lockstep", "gui"))
    assert reason == "sim has no parameter 'physics_engin'; did you mean 'physics_engine'?"
    far = unknown_parameter_reason("sim", "xyz", ("lockstep", "gui"))
    assert far == "sim has no parameter 'xyz'; its parameters are gui, lockstep" and "\n" not in far


def test_declared_names_runs_the_declarations_on_a_recorder() -> None:
    """declared_names lists what the declaration code declares, in order, then rclpy's and heeltoe's own."""

    def declare(node: DeclarationRecorder) -> None:
        node.declare_parameter("a", 1.0)
        node.declare_parameters("ns", [("b", 2), ("c", "x")])
        assert node.get_parameter("a").value == 1.0 and node.has_parameter("ns.b")

    assert declared_names(declare) == ("a", "ns.b", "ns.c", *COMMON_PARAMETERS)


def test_each_node_lists_its_contract_parameters(declared: dict[str, tuple[str, ...]]) -> None:
    """Each node's names hold its contract parameters, strict_parameters and rclpy's, each once."""
    assert {"n_steps", "step_length", "heel_toe", "ik_method", "robot_config"} <= set(declared["planner"])
    assert {"rate_hz", "preview_time", "zmp_feedback", "zmp_feedback_gain", "autostart"} <= set(declared["controller"])
    assert {"physics_rate_hz", "control_rate_hz", "lockstep", "stand_height", "gui"} <= set(declared["sim"])
    for names in declared.values():
        assert set(COMMON_PARAMETERS) <= set(names) and len(names) == len(set(names))


def test_rclpy_declares_exactly_ros_parameters() -> None:
    """A bare rclpy node declares exactly ROS_PARAMETERS (the names every node has besides its own)."""
    rclpy = pytest.importorskip("rclpy")
    from rclpy.node import Node

    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    try:
        node = Node("heeltoe_test_bare_node", context=ctx, start_parameter_services=False)
        try:
            assert set(node._parameters) == set(ROS_PARAMETERS)  # noqa: SLF001
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_walk_refuses_an_undeclared_name_and_accepts_declared_ones(walk: SimpleNamespace, declared: dict) -> None:
    """walk.py's check: a typo in any node is named with its closest name; declared names and the
    config/*.yaml files pass."""
    params = walk.parse_params(["sim.physics_engin:=mujoco", "controller.zmp_feedbak_gain:=0.5", "planner.n_steps:=4"])
    assert walk.unknown_parameters(params, declared) == (
        "sim has no parameter 'physics_engin'; did you mean 'physics_engine'?; "
        "controller has no parameter 'zmp_feedbak_gain'; did you mean 'zmp_feedback_gain'?"
    )
    ok = walk.parse_params(["planner.step_length:=0.5", "controller.use_sim_time:=true", "sim.strict_parameters:=false"])
    assert walk.unknown_parameters(ok, declared) == ""
