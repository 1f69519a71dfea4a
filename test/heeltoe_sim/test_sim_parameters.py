"""The sim node's own parameters (:mod:`heeltoe_sim.sim_parameters`), in process: ranges, the
integer rate ratio, the stand height's reach and the value types, each refusal naming the value
and the limit; which changes need a new world."""

from __future__ import annotations

import dataclasses

from heeltoe_model.robot import load_robot
from heeltoe_sim.sim_parameters import SimSettings, check_settings, needs_rebuild, refusal

S = SimSettings(physics_rate_hz=1000.0, control_rate_hz=200.0, lockstep=True, real_time_factor=1.0,
                push_duration=0.1, stand_height=0.55, lockstep_timeout=5.0)
ROBOT = load_robot()


def test_the_defaults_pass() -> None:
    assert check_settings(S, ROBOT) is None
    assert refusal(S, [("push_duration", 0.2), ("lockstep", False), ("gui", True)], ROBOT) is None


def test_refusals_name_the_value_and_the_limit() -> None:
    assert refusal(S, [("control_rate_hz", 5000.0)], ROBOT) == (
        "control_rate_hz = 5000.0 is outside the allowed range [1.0, 2000.0]")
    assert refusal(S, [("control_rate_hz", 300)], ROBOT) is not None  # 1000 / 300: not an integer ratio
    assert refusal(S, [("real_time_factor", "fast")], ROBOT) == "real_time_factor = 'fast' must be a number"
    assert refusal(S, [("real_time_factor", True)], ROBOT) == "real_time_factor = True must be a number"
    assert refusal(S, [("lockstep", 1)], ROBOT) == "lockstep = 1 must be a bool"
    short = dataclasses.replace(ROBOT, thigh_length=0.25)  # the hip-ankle distance reaches 0.6 m
    why = refusal(S, [("stand_height", 0.65)], short)
    assert why is not None and why.startswith("stand_height = 0.65: ") and "out of reach" in why


def test_rebuild() -> None:
    assert not needs_rebuild(S, dataclasses.replace(S, push_duration=0.3, lockstep=False))
    assert needs_rebuild(S, dataclasses.replace(S, stand_height=0.5))
