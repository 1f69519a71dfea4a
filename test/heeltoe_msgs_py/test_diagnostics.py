"""heeltoe_msgs_py.diagnostics: the one /diagnostics parser (ROS-free, on duck-typed messages)."""

from __future__ import annotations

from types import SimpleNamespace

from heeltoe_msgs_py import diagnostics as dg


def _array(*statuses: tuple[str, bytes | int, str, dict[str, str]]) -> SimpleNamespace:
    return SimpleNamespace(status=[
        SimpleNamespace(name=n, level=lv, message=m, values=[SimpleNamespace(key=k, value=v) for k, v in vals.items()])
        for n, lv, m, vals in statuses
    ])


def test_the_named_nodes_values_come_with_its_message_and_level():
    """The first status whose name contains the node's: its values, plus message and level (bytes
    or int level as a decimal string); a value named like them wins; no such status: None."""
    msg = _array(
        ("/heeltoe_sim", b"\x00", "lockstep", {dg.CONTROLLER: dg.CONTROLLER_PRESENT}),
        ("/heeltoe_controller", b"\x02", "FALLEN: tilt", {dg.STATE: "FALLEN", dg.REASON: "tilt"}),
        ("/heeltoe_planner", 1, "planning", {dg.MESSAGE: "own"}),
    )
    ctrl = dg.diag_values(msg, "heeltoe_controller")
    assert ctrl == {dg.STATE: "FALLEN", dg.REASON: "tilt", dg.MESSAGE: "FALLEN: tilt", dg.LEVEL: "2"}
    assert dg.diag_values(msg, "heeltoe_planner") == {dg.MESSAGE: "own", dg.LEVEL: "1"}
    assert dg.diag_values(msg)[dg.CONTROLLER] == "present"  # type: ignore[index]
    assert dg.diag_values(msg, "heeltoe_recorder") is None


def test_the_state_is_the_state_value_else_the_messages_first_word():
    assert dg.state_of({dg.STATE: "WALKING", dg.MESSAGE: "IDLE: x"}) == "WALKING"
    assert dg.state_of({dg.MESSAGE: "DONE"}) == "DONE"
    assert dg.state_of({dg.MESSAGE: ""}) == "?" and dg.state_of(None) == "?"
