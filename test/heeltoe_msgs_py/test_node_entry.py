"""What every node module shares from heeltoe_msgs_py: parameter declarations from ROS-free specs
(the descriptor follows the default's type), the range check, the shutdown-tolerant publish and
the entry points (``parameter_names`` from the node's own declarations)."""

from __future__ import annotations

from typing import Any

import pytest
from rcl_interfaces.msg import ParameterType

from heeltoe_msgs_py import base_node as bn
from heeltoe_msgs_py.parameter_names import COMMON_PARAMETERS, DeclarationRecorder, ParameterSpec, check_range

SPECS = (
    ParameterSpec("rate", 200.0, "a rate [Hz]", 1.0, 1000.0),
    ParameterSpec("ticks", 3, "a count", 0, 20),
    ParameterSpec("on", True, "a switch", read_only=True),
    ParameterSpec("mode", "a", "a mode", choices=("a", "b")),
)


def test_spec_descriptor_follows_the_default_type() -> None:
    """float -> double with its range, int -> integer with its range, bool, str with its choices."""
    d = [bn.spec_descriptor(p) for p in SPECS]
    assert d[0].type == ParameterType.PARAMETER_DOUBLE and d[0].floating_point_range[0].to_value == 1000.0
    assert d[1].type == ParameterType.PARAMETER_INTEGER and d[1].integer_range[0].to_value == 20
    assert d[2].type == ParameterType.PARAMETER_BOOL and d[2].read_only
    assert d[3].type == ParameterType.PARAMETER_STRING and "one of: a, b" in d[3].description


def test_declare_specs_declares_in_order() -> None:
    rec = DeclarationRecorder()
    bn.declare_specs(rec, SPECS)
    assert rec.names == ("rate", "ticks", "on", "mode") and rec.defaults["ticks"] == 3


def test_check_range_names_the_value_and_the_limit() -> None:
    assert check_range("rate", 5.0, 1.0, 10.0) is None
    assert check_range("rate", 50.0, 1.0, 10.0) == "rate = 50.0 is outside the allowed range [1.0, 10.0]"
    assert "finite" in str(check_range("rate", float("nan"), 1.0, 10.0))
    assert check_range("rate", True, 1.0, 10.0) == "rate = True must be a number"


class _Node:
    def __init__(self, ok: bool) -> None:
        self.context = type("C", (), {"ok": lambda self: ok})()

    @staticmethod
    def _declare_parameters(node: Any) -> None:
        bn.declare_specs(node, SPECS[:2])


class _Pub:
    def __init__(self, err: str) -> None:
        self.err = err

    def publish(self, msg: object) -> None:
        raise RuntimeError(self.err)


def test_publish_tolerates_only_a_shutting_down_context() -> None:
    """An error once the context is gone (or "context is invalid") is swallowed; others are raised."""
    bn.publish(_Node(ok=False), _Pub("anything"), object())
    bn.publish(_Node(ok=True), _Pub("publisher's context is invalid"), object())
    with pytest.raises(RuntimeError, match="boom"):
        bn.publish(_Node(ok=True), _Pub("boom"), object())


def test_node_entry_parameter_names_are_the_declarations_and_the_common_ones() -> None:
    entry = bn.NodeEntry(_Node)
    assert entry.parameter_names() == ("rate", "ticks", *COMMON_PARAMETERS)
