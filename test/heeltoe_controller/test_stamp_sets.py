"""The controller node's observation protocol (:class:`heeltoe_controller.stamp_sets.ObservationGate`),
in process: what the node does with each message of the five sensor topics -- ticks on complete
sets, re-sends answered from the cache, stale duplicates and old-episode messages dropped, sim
resets detected, missed ticks counted, FAULT ticks answered with the held command."""

from __future__ import annotations

from heeltoe_controller.stamp_sets import OLD_EPISODE_LEAD_TICKS, Admit, Next, ObservationGate

P = 0.005  # control period [s]
NS = 5_000_000  # one period [ns]
TOPICS = ("odom", "imu", "l", "r", "js")  # the sim's order: /joint_states closes the set
EP_A, EP_B = "episode:0000000a-0", "episode:0000000a-1"


def _gate() -> ObservationGate:
    return ObservationGate(len(TOPICS), "js", P)


def _send(gate: ObservationGate, k: int, tag: str | None = EP_A, fault: bool = False,
          topics: tuple[str, ...] = TOPICS) -> list[object]:
    """Offer the set of tick k the way the node does: admit, start an episode if told, keep.
    Answers what happened, in order (Admit / Next values, "reset")."""
    seen: list[object] = []
    for topic in topics:
        adm = gate.admit(topic, k * NS, tag if topic == "js" else None, P)
        if adm.kind in (Admit.RESEND, Admit.DROP):
            seen.append(adm.kind)
            continue
        if adm.kind is Admit.NEW_EPISODE:
            gate.new_episode(k * NS)
            seen.append("reset")
        nxt = gate.keep(topic, k * NS, f"stamp{k}", (topic, k), adm.fresh, P, fault)
        if nxt is not Next.WAIT:
            seen.append(nxt)
    return seen


def _answer(gate: ObservationGate, k: int) -> tuple[dict[str, object], object, int]:
    entry, stamp, missed = gate.take(k * NS, P)
    gate.answered(k * NS, f"cmd{k}")
    return entry, stamp, missed


def test_a_complete_set_is_a_tick_once_and_a_resend_is_answered_from_the_cache() -> None:
    gate = _gate()
    assert _send(gate, 1) == [Next.TICK]
    entry, stamp, missed = _answer(gate, 1)
    assert stamp == "stamp1" and entry == {t: (t, 1) for t in TOPICS} and missed == 0
    assert gate.episode == EP_A
    # the sim re-sends the identical observation: only /joint_states is answered, from the cache
    adm = gate.admit("js", NS, EP_A, P)
    assert adm.kind is Admit.RESEND and adm.cached == "cmd1"
    assert gate.lockstep.duplicates == 1
    for topic in TOPICS[:-1]:  # the other re-sent messages are kept but are no new tick
        adm = gate.admit(topic, NS, None, P)
        assert adm.kind is Admit.KEEP and gate.keep(topic, NS, "s", 0, adm.fresh, P, False) is Next.WAIT


def test_missed_ticks_and_a_stale_duplicate() -> None:
    gate = _gate()
    for k in (1, 2):
        assert _send(gate, k) == [Next.TICK]
        _answer(gate, k)
    assert _send(gate, 5) == [Next.TICK]
    assert _answer(gate, 5)[2] == 2  # ticks 3 and 4 never answered
    assert gate.admit("js", 2 * NS, EP_A, P).kind is Admit.DROP  # a late duplicate of this episode
    assert gate.lockstep.stale == 1


def test_the_timer_finds_the_newest_complete_set() -> None:
    gate = _gate()
    assert gate.due(P) is None
    _send(gate, 1, topics=TOPICS[:-1])  # incomplete: the timer defers
    assert gate.due(P) is None
    assert _send(gate, 1, topics=("js",)) == [Next.TICK]
    assert gate.due(P) == NS


def test_fault_answers_an_incomplete_tick_with_the_held_command() -> None:
    gate = _gate()
    assert _send(gate, 1, topics=("odom", "js"), fault=True) == [Next.HOLD]
    assert gate.hold(NS) == "stamp1" and gate.sets.last_answered_ns == NS
    assert gate.hold(7 * NS) is None  # never seen: not answered


def test_a_new_episode_tag_is_a_reset_and_old_messages_are_dropped() -> None:
    gate = _gate()
    for k in range(100, 103):
        _send(gate, k)
        _answer(gate, k)
    # the sim reset to t = 0.005: the new episode's first set, its /joint_states with a new tag
    assert _send(gate, 1, tag=EP_B, topics=TOPICS[:-1]) == []  # kept aside: older, not fresh
    assert gate.sets.last_stamp["odom"] == 102 * NS * 1e-9
    assert gate.admit("js", NS, EP_B, P).kind is Admit.NEW_EPISODE
    gate.new_episode(NS)
    assert gate.sets.last_answered_ns is None and gate.lockstep.cached(NS) is None
    assert gate.sets.last_stamp == {t: NS * 1e-9 for t in TOPICS[:-1]}  # the kept-aside ones count fresh
    assert gate.keep("js", NS, "stamp1", 0, True, P, False) is Next.TICK
    _answer(gate, 1)
    assert gate.episode == EP_B
    # an IMU message in flight from the old episode is dropped; one close ahead is the new episode's
    assert gate.admit("imu", 101 * NS, None, P).kind is Admit.DROP
    assert gate.admit("imu", (1 + OLD_EPISODE_LEAD_TICKS) * NS, None, P).kind is Admit.KEEP
    # an observation tagged with another episode than the current one is always a new episode
    assert gate.admit("js", 102 * NS, EP_A, P).kind is Admit.NEW_EPISODE  # another tag: a new episode again


def test_untagged_stamps_going_back_start_a_new_episode() -> None:
    gate = _gate()
    for k in (10, 11):
        _send(gate, k, tag=None)
        _answer(gate, k)
    assert gate.episode == ""
    adm = gate.admit("js", 2 * NS, None, P)
    assert adm.kind is Admit.NEW_EPISODE and adm.last_answered_ns == 11 * NS and adm.fresh
    # only /joint_states closes a tick: an older message of another topic is kept, not fresh
    gate2 = _gate()
    _send(gate2, 10, tag=None)
    _answer(gate2, 10)
    adm = gate2.admit("imu", 2 * NS, None, P)
    assert adm.kind is Admit.KEEP and not adm.fresh
