"""The lockstep protocol (heeltoe_msgs_py.lockstep) in process, against a lossy link.

A model sim (a state that only the commands move) and a model controller (whose answer depends
on how many ticks it has computed, so a tick computed twice would show) talk through a link
that drops, duplicates, delays or reorders single messages, on a virtual clock.  Every case must
give the undisturbed trajectory, with no lockstep timeout and no tick computed twice.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass, field
from typing import Any

import pytest

from heeltoe_msgs_py.lockstep import (
    Action,
    ControllerLockstep,
    SimLockstep,
    Verdict,
    episode_tag,
    parse_episode,
)

PERIOD_NS = 5_000_000
PARTS = ("odom", "imu", "l_ft", "r_ft", "joint_states")  # joint_states last: it closes the set
LATENCY = 0.001  # [s] virtual, per message
N_TICKS = 12


@dataclass(order=True)
class _Msg:
    at: float
    seq: int
    to: str = field(compare=False)  # "ctrl" | "sim"
    kind: str = field(compare=False)  # a PART or "cmd"
    stamp: int = field(compare=False)
    tag: str | None = field(compare=False)
    value: Any = field(compare=False)


class Link:
    """Delivers messages after LATENCY; ``impair(msg, n)`` (n: how many times this (kind, stamp)
    was sent before) returns the list of extra delays, one per copy to deliver ([] = dropped)."""

    def __init__(self, impair: Any) -> None:
        self.q: list[_Msg] = []
        self.seq = itertools.count()
        self.sent: dict[tuple[str, str, int], int] = {}
        self.impair = impair

    def send(self, now: float, to: str, kind: str, stamp: int, tag: str | None, value: Any) -> None:
        key = (to, kind, stamp)
        n = self.sent.get(key, 0)
        self.sent[key] = n + 1
        for extra in self.impair(to, kind, stamp // PERIOD_NS, n):
            heapq.heappush(self.q, _Msg(now + LATENCY + extra, next(self.seq), to, kind, stamp, tag, value))

    def next_time(self) -> float:
        return self.q[0].at if self.q else float("inf")

    def pop(self) -> _Msg:
        return heapq.heappop(self.q)


class ModelController:
    def __init__(self, link: Link) -> None:
        self.link = link
        self.ls: ControllerLockstep[tuple[int, str | None, float]] = ControllerLockstep(0.5 * PERIOD_NS)
        self.sets: dict[int, dict[str, float]] = {}
        self.computed = 0  # ticks computed in this episode: part of every answer

    def receive(self, now: float, m: _Msg) -> None:
        if m.kind == "joint_states":
            v = self.ls.classify(m.stamp, m.tag)
            if v is Verdict.DUPLICATE and (cached := self.ls.cached(m.stamp)) is not None:
                self.ls.note(v, m.tag)
                self.link.send(now, "sim", "cmd", cached[0], cached[1], cached[2])
                return
            if v is Verdict.STALE:
                self.ls.note(v, m.tag)
                return
            self.ls.note(v, m.tag)
            if v is Verdict.NEW_EPISODE:
                self.computed = 0
                self.sets = {k: e for k, e in self.sets.items() if k == m.stamp}
        elif self.ls.last_ns is not None and m.stamp <= self.ls.last_ns and m.stamp != 0:
            return  # an old tick's part
        entry = self.sets.setdefault(m.stamp, {})
        entry[m.kind] = m.value
        if len(entry) == len(PARTS) and (self.ls.last_ns is None or m.stamp > self.ls.last_ns):
            del self.sets[m.stamp]
            values = set(entry.values())
            assert len(values) == 1, f"a set mixes ticks: {entry}"
            cmd = values.pop() * 0.5 + 1.0 + 0.01 * self.computed
            self.computed += 1
            answer = (m.stamp, self.ls.episode, cmd)
            self.ls.answered(m.stamp, answer)
            self.link.send(now, "sim", "cmd", *answer)


class ModelSim:
    def __init__(self, link: Link, nonce: int = 7) -> None:
        self.link = link
        self.ls = SimLockstep(nonce=nonce, resend_interval=0.1, timeout=1.0)
        self.x = 1.0
        self.k = 0
        self.trajectory: list[tuple[int, float, float]] = []  # (stamp, state, command)
        self.cmd: float | None = None

    def publish(self, now: float) -> None:
        for part in PARTS:
            self.link.send(now, "ctrl", part, self.k * PERIOD_NS, self.ls.episode if part == "joint_states" else None, self.x)

    def begin(self, now: float) -> None:
        self.cmd = None
        self.publish(now)
        self.ls.begin(self.k * PERIOD_NS, now)

    def receive(self, m: _Msg) -> None:
        if self.ls.offer(m.stamp, m.tag) is Verdict.TICK:
            self.cmd = m.value

    def reset(self, now: float) -> None:
        self.ls.reset()
        self.x, self.k = 1.0, 0
        self.trajectory = []
        self.begin(now)


def run(impair: Any = lambda to, kind, k, n: [0.0], reset_at: tuple[int, str] | None = None,
        ticks: int = N_TICKS) -> tuple[ModelSim, ModelController]:
    """Lockstep until ``ticks`` ticks are stepped; ``reset_at`` = (tick, "published" | "answered"):
    reset the sim once, after that tick's observation went out resp. after its command was sent."""
    link = Link(impair)
    sim, ctrl = ModelSim(link), ModelController(link)
    now = 0.0
    sim.begin(now)
    did_reset = False
    for _ in range(100_000):
        if reset_at and not did_reset and sim.k == reset_at[0] and (
            reset_at[1] == "published" or link.sent.get(("sim", "cmd", sim.k * PERIOD_NS), 0) > 0
        ):
            did_reset = True
            sim.reset(now)
            continue
        if sim.cmd is not None:
            sim.trajectory.append((sim.k * PERIOD_NS, sim.x, sim.cmd))
            sim.x = sim.x * 0.9 + sim.cmd
            sim.k += 1
            if len(sim.trajectory) == ticks:
                return sim, ctrl
            sim.begin(now)
            continue
        action, wait = sim.ls.poll(now)
        if action is Action.RESEND:
            sim.publish(now)
            continue
        assert action is Action.WAIT, f"lockstep timeout at tick {sim.k}"
        t_next = link.next_time()
        if t_next > now + wait:
            now += wait
            continue
        now = t_next
        m = link.pop()
        (ctrl.receive(now, m) if m.to == "ctrl" else sim.receive(m))
    raise AssertionError("did not finish")


REFERENCE = run()[0].trajectory


def _only(to: str, kind: str, k: int, copies: list[float]) -> Any:
    """Impair only the first transmission of (to, kind) at tick k."""
    return lambda to_, kind_, k_, n: copies if (to_, kind_, k_, n) == (to, kind, k, 0) else [0.0]


def test_undisturbed_run_is_plain_lockstep() -> None:
    sim, ctrl = run()
    assert len(REFERENCE) == N_TICKS
    assert sim.ls.resends == 0 and sim.ls.stale == 0 and ctrl.ls.duplicates == 0
    assert ctrl.computed == N_TICKS


@pytest.mark.parametrize("part", PARTS)
@pytest.mark.parametrize("k", [0, 5])
def test_drop_any_one_observation_message(part: str, k: int) -> None:
    sim, ctrl = run(_only("ctrl", part, k, []))
    assert sim.trajectory == REFERENCE
    assert sim.ls.resends == 1 and sim.ls.timeouts == 0
    assert ctrl.computed == N_TICKS  # the re-send completed the set; nothing computed twice
    # joint_states lost: the re-send is the first; any other part lost: its joint_states is a duplicate
    assert ctrl.ls.duplicates == (0 if part == "joint_states" else 1)


@pytest.mark.parametrize("k", [0, 5])
def test_drop_the_command(k: int) -> None:
    sim, ctrl = run(_only("sim", "cmd", k, []))
    assert sim.trajectory == REFERENCE
    assert sim.ls.resends == 1 and sim.ls.timeouts == 0
    assert ctrl.ls.duplicates == 1 and ctrl.computed == N_TICKS  # answered from the cache


@pytest.mark.parametrize("kind", PARTS + ("cmd",))
def test_duplicate_any_one_message(kind: str) -> None:
    to = "sim" if kind == "cmd" else "ctrl"
    sim, ctrl = run(_only(to, kind, 3, [0.0, 0.0005]))
    assert sim.trajectory == REFERENCE
    assert sim.ls.resends == 0 and ctrl.computed == N_TICKS
    if kind == "cmd":
        assert sim.ls.duplicates == 1
    if kind == "joint_states":
        assert ctrl.ls.duplicates == 1  # answered again, from the cache; the sim ignores the second
        assert sim.ls.duplicates == 1


@pytest.mark.parametrize("kind", PARTS + ("cmd",))
def test_delay_any_one_message_past_the_resend(kind: str) -> None:
    to = "sim" if kind == "cmd" else "ctrl"
    sim, ctrl = run(_only(to, kind, 4, [0.25]))
    assert sim.trajectory == REFERENCE
    assert sim.ls.timeouts == 0 and ctrl.computed == N_TICKS
    assert sim.ls.resends == 1


def test_reordered_observation_and_late_old_ticks() -> None:
    # every message of tick 2 reversed (joint_states first), and tick 6's joint_states delivered
    # after the next tick's: both are repaired or ignored
    def impair(to: str, kind: str, k: int, n: int) -> list[float]:
        if to == "ctrl" and k == 2 and n == 0:
            return [0.0009 - 0.0002 * PARTS.index(kind)]
        if to == "ctrl" and kind == "joint_states" and k == 6 and n == 0:
            return [0.104]  # arrives two ticks later (its re-send was answered at +0.1 s)
        return [0.0]

    sim, ctrl = run(impair)
    assert sim.trajectory == REFERENCE
    assert sim.ls.timeouts == 0 and ctrl.computed == N_TICKS
    assert ctrl.ls.stale == 1  # the late tick-6 joint_states, after tick 7 was answered


@pytest.mark.parametrize("when", ["published", "answered"])
@pytest.mark.parametrize("k", [0, 4])
def test_reset_in_the_middle_of_a_tick(when: str, k: int) -> None:
    # the sim resets after tick k's observation went out (or after its command was sent, still
    # in flight): the old episode's messages are stale, the new one runs like the reference
    sim, ctrl = run(reset_at=(k, when))
    assert sim.trajectory == REFERENCE
    assert sim.ls.timeouts == 0
    assert ctrl.computed == N_TICKS  # counted from the new episode's first tick
    assert ctrl.ls.episodes == 1


def test_reset_in_the_middle_of_a_tick_with_a_lost_message() -> None:
    # the new episode's first joint_states is lost too: its re-send starts the episode
    sim, ctrl = run(impair=lambda to, kind, k, n: [] if (to, kind, k, n) == ("ctrl", "joint_states", 0, 1) else [0.0],
                    reset_at=(0, "answered"))
    assert sim.trajectory == REFERENCE
    assert sim.ls.timeouts == 0 and ctrl.ls.episodes == 1


def test_episode_tags() -> None:
    assert parse_episode(episode_tag(0xABC, 3)) == "episode:00000abc-3"
    assert parse_episode("") is None and parse_episode("odom") is None and parse_episode("episode:") is None
    ls = SimLockstep(nonce=1)
    first = ls.episode
    assert ls.reset() != first


def test_controller_untagged_observations_keep_the_stamps_going_back_rule() -> None:
    ls: ControllerLockstep[str] = ControllerLockstep(0.5 * PERIOD_NS)
    assert ls.classify(10 * PERIOD_NS, None) is Verdict.TICK
    ls.note(Verdict.TICK, None)
    ls.answered(10 * PERIOD_NS, "a")
    assert ls.classify(10 * PERIOD_NS, None) is Verdict.DUPLICATE and ls.cached(10 * PERIOD_NS) == "a"
    assert ls.classify(0, None) is Verdict.NEW_EPISODE  # a reset of an untagged publisher
    assert ls.classify(11 * PERIOD_NS, None) is Verdict.TICK


def test_controller_tagged_episodes() -> None:
    ls: ControllerLockstep[str] = ControllerLockstep(0.5 * PERIOD_NS)
    a, b = episode_tag(1, 0), episode_tag(1, 1)
    ls.note(ls.classify(0, a), a)
    ls.answered(0, "a0")
    # a reset straight after t = 0: the new episode's t = 0 is not a duplicate of the old one's
    assert ls.classify(0, b) is Verdict.NEW_EPISODE
    ls.note(Verdict.NEW_EPISODE, b)
    assert ls.cached(0) is None
    ls.answered(0, "b0")
    ls.note(ls.classify(PERIOD_NS, b), b)
    ls.answered(PERIOD_NS, "b1")
    assert ls.classify(0, b) is Verdict.STALE  # a late duplicate of this episode
    assert ls.classify(PERIOD_NS, a) is Verdict.NEW_EPISODE  # another tag (e.g. a restarted sim)


def test_sim_timeout_when_nobody_answers() -> None:
    ls = SimLockstep(nonce=1, resend_interval=0.1, timeout=0.35)
    ls.begin(0, 0.0)
    actions = []
    now = 0.0
    while True:
        a, wait = ls.poll(now)
        actions.append(a)
        if a is Action.TIMEOUT:
            break
        now += wait
    assert actions.count(Action.RESEND) == 3 and ls.timeouts == 1
    assert ls.offer(0, ls.episode) is Verdict.TICK  # a late answer is still the awaited tick's
    assert ls.offer(0, episode_tag(2, 0)) is Verdict.STALE
