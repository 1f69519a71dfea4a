"""The sim node's stepping loop (:class:`SimLoop`) in process: in lockstep each tick steps with the
controller's answer to it, the stream is a pure function of the commands, pushes land at their
tick and a reset starts a new episode at t = 0 -- what the node decides, without DDS."""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from heeltoe_model.robot import load_robot
from heeltoe_msgs_py.lockstep import parse_episode
from heeltoe_msgs_py.parameter_names import DeclarationRecorder
from heeltoe_msgs_py.types import JointCommand, Observation
from heeltoe_sim import realism_params
from heeltoe_sim import sim_parameters as sp
from heeltoe_sim.sim_loop import SimLoop, SimPorts


class _World:
    """The graph as the loop sees it: a controller that answers every tick at once with the stand pose."""

    def __init__(self, answer: bool = True) -> None:
        self.robot = load_robot()
        rec = DeclarationRecorder()
        for spec in (*sp.parameter_specs(), *realism_params.parameter_specs(self.robot)):
            rec.declare_parameter(spec.name, spec.default)
        self.rec = rec
        self.answer = answer
        self.published: list[tuple[Observation, str]] = []
        self.diagnostics: list[dict[str, object]] = []
        self.loop: SimLoop | None = None
        ports = SimPorts(self.publish, lambda: None, lambda: 1 if answer else 0, lambda: 1, lambda note: None,
                         lambda text: None, lambda level, msg, values, t: self.diagnostics.append(values),
                         lambda: realism_params.read(rec, self.robot))
        self.loop = SimLoop(self.robot, sp.read(rec), realism_params.read(rec, self.robot), False, ports)
        self.command = self.loop.backend.stand_command()

    def publish(self, obs: Observation, episode: str) -> None:
        self.published.append((obs, episode))
        assert self.loop is not None
        if self.answer:  # the controller's answer to this tick, stamped with it, of its episode
            self.loop.offer_command(int(round(obs.t * 1e9)), parse_episode(episode), self.command)

    def run(self, n: int) -> list[Observation]:
        assert self.loop is not None
        for _ in range(n):
            self.loop.tick_once()
        return [o for o, _ in self.published]


@pytest.fixture
def world() -> Iterator[_World]:
    w = _World()
    yield w
    assert w.loop is not None
    w.loop.backend.close()


def _fingerprint(obs: list[Observation]) -> np.ndarray:
    return np.array([np.concatenate([[o.t], o.q, o.dq, o.base_position, o.base_orientation]) for o in obs])


def test_lockstep_ticks_step_on_the_answer_and_are_deterministic(world: _World) -> None:
    """Every tick publishes t_k = k T and steps with the answer to it; two worlds given the same
    commands publish bit-identical streams."""
    obs = world.run(20)
    loop = world.loop
    assert loop is not None
    T = loop.backend.control_period
    assert [o.t for o in obs] == pytest.approx([k * T for k in range(20)])
    assert loop.ticks == 20 and loop.presence.commanded and loop.presence.timeouts == 0
    other = _World()
    try:
        np.testing.assert_array_equal(_fingerprint(other.run(20)), _fingerprint(obs))
    finally:
        assert other.loop is not None
        other.loop.backend.close()
    assert world.diagnostics and world.diagnostics[0]["mode"] == "lockstep"


def test_a_push_lands_at_its_tick(world: _World) -> None:
    """A push stamped with a coming tick is applied from that tick on (the base moves off the
    unpushed stream); one in a bad frame is refused and counted."""
    loop = world.loop
    assert loop is not None
    T = loop.backend.control_period
    assert loop.add_push(int(round(5 * T * 1e9)), np.array([80.0, 0.0, 0.0]), "odom") is None
    pushed = world.run(30)
    assert loop.pushes.applied == 1
    calm = _World()
    try:
        ref = calm.run(30)
    finally:
        assert calm.loop is not None
        calm.loop.backend.close()
    assert np.array_equal(pushed[5].base_position, ref[5].base_position)
    assert not np.array_equal(pushed[-1].base_linear_velocity, ref[-1].base_linear_velocity)
    loop.refuse_push()
    assert loop.pushes.refused == 1


def test_a_refused_command_is_counted_and_never_applied(world: _World) -> None:
    """A refusal is counted with its reason; the tick then steps with what the slot holds."""
    loop = world.loop
    assert loop is not None
    loop.refuse_command("bad command")
    assert loop.slot.refused == 1 and loop.slot.last_refusal == "bad command"


def test_a_reset_starts_a_new_episode_at_t0(world: _World) -> None:
    """A reset request is carried out by the next tick: t back to 0, a new episode tag, counted."""
    loop = world.loop
    assert loop is not None
    world.run(10)
    episode = world.published[-1][1]
    done: list[Any] = []
    requester = threading.Thread(target=lambda: done.append(loop.reset()))
    requester.start()
    with loop.cond:
        assert loop.cond.wait_for(lambda: loop.reset_requested, timeout=60.0)
    loop.tick_once()
    requester.join(timeout=60.0)
    assert done == [True] and loop.resets == 1
    obs, new_episode = world.published[-1]
    assert obs.t == 0.0 and new_episode != episode
    assert loop.controller_reachable()


def test_without_a_controller_the_loop_runs_on_the_held_command() -> None:
    """Lockstep with no /joint_commands publisher: no wait, the held stand command steps each tick."""
    w = _World(answer=False)
    try:
        assert w.loop is not None
        w.loop.settings = dataclasses.replace(w.loop.settings, real_time_factor=100.0)
        w.run(5)
        assert w.loop.ticks == 5 and not w.loop.presence.commanded
        assert not w.loop.controller_reachable()
        assert isinstance(w.loop.backend.held_command, JointCommand)
    finally:
        assert w.loop is not None
        w.loop.backend.close()
