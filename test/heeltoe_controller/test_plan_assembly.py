"""The controller node builds a plan only from messages of one plan: the planner stamps the
trajectory and both paths of a plan alike, and a set with two stamps (one plan's trajectory with
the previous plan's paths, as a reader matching while the planner publishes receives them) waits."""

from __future__ import annotations

from types import SimpleNamespace

import pytest


def _msg(sec: int, nanosec: int = 0) -> SimpleNamespace:
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)))


def test_one_plan_is_not_mixed_and_two_plans_are() -> None:
    """Equal stamps: one plan; a differing one: a mixed set; unstamped (zero) sets are not judged."""
    from heeltoe_controller.plan_intake import mixes_plans as _mixes_plans

    assert not _mixes_plans([_msg(5, 7), _msg(5, 7), _msg(5, 7)])
    assert _mixes_plans([_msg(6, 1), _msg(5, 7), _msg(5, 7)])
    assert not _mixes_plans([_msg(0), _msg(0), _msg(0)])
    assert not _mixes_plans([_msg(0), _msg(5, 7), _msg(5, 7)])


@pytest.mark.parametrize("stamp_ns", [0, 1_797_607_333_491_896_022])
def test_plan_messages_share_one_stamp(stamp_ns: int) -> None:
    """plan_messages gives the trajectory and both paths the stamp it is given."""
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.plan import make_plan
    from heeltoe_planner.plan_topics import plan_messages

    plan = make_plan(WalkParams(n_steps=2), load_robot(), whole_body=False)
    traj, zmp, com, _ = plan_messages(plan, stamp_ns)
    stamps = {(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec) for m in (traj, zmp, com)}
    assert stamps == {stamp_ns}
