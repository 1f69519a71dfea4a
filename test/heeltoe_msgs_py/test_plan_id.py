"""The plan identity grammar of the joint trajectory's frame_id (heeltoe_msgs_py.plan_id, issue #14)."""

from __future__ import annotations

import pytest

from heeltoe_msgs_py.plan_id import PlanId, format_plan_id, parse_plan_id
from heeltoe_msgs_py.types import MessageError


@pytest.mark.parametrize(
    "frame, expected",
    [
        ("whole_body", PlanId("whole_body")),
        ("three_mass", PlanId("three_mass")),
        ("", PlanId("")),
        ("whole_body;seq=7", PlanId("whole_body", 7)),
        ("three_mass;seq=0;splice=2.600000", PlanId("three_mass", 0, 2.6)),
        ("whole_body;splice=1.5;seq=3", PlanId("whole_body", 3, 1.5)),
    ],
)
def test_parse(frame, expected):
    pid = parse_plan_id(frame)
    assert pid == expected
    assert pid.is_update == (expected.splice_time is not None)
    assert frame.split(";")[0] == pid.model  # the model stays readable as the first field


@pytest.mark.parametrize("model, seq, splice", [("whole_body", None, None), ("three_mass", 12, None), ("whole_body", 3, 2.6)])
def test_round_trip(model, seq, splice):
    assert parse_plan_id(format_plan_id(model, seq, splice)) == PlanId(model, seq, splice)


@pytest.mark.parametrize(
    "frame, word",
    [
        ("odom", "model"),
        ("whole_body;seq=-1", "seq"),
        ("whole_body;seq=1.5", "seq"),
        ("whole_body;seq=", "seq"),
        ("whole_body;splice=nan", "splice"),
        ("whole_body;splice=-2", "splice"),
        ("whole_body;splice=inf", "splice"),
        ("whole_body;seq=1;seq=2", "new key"),
        ("whole_body;start", "key=value"),
        ("whole_body;foo=1", "unknown field"),
        ("whole_body;seq=" + "9" * 30, "seq"),
    ],
)
def test_malformed_is_refused_naming_the_field(frame, word):
    with pytest.raises(MessageError, match=word):
        parse_plan_id(frame)


@pytest.mark.parametrize("kw", [{"model": "odom"}, {"seq": -1}, {"seq": True}, {"splice_time": float("nan")}])
def test_format_refuses_values_outside_the_grammar(kw):
    args = {"model": "whole_body", "seq": None, "splice_time": None} | kw
    with pytest.raises(MessageError):
        format_plan_id(args["model"], args["seq"], args["splice_time"])
