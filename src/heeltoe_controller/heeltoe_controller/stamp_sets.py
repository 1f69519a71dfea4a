"""The controller node's observation sets by stamp, ROS-free: the five sensor messages of one
tick arrive one by one; :class:`StampSets` keeps them by stamp until the set is complete and
answered, keeps the newest stamp of each topic (freshness), counts ticks skipped between answered
ones, and separates episodes: stamps going back (a sim reset) start a new one, and messages still
in flight from the old episode are recognised and dropped.

Timing (the protocol agreed with the sim): at tick t_k the sim publishes ``/clock = t_k`` and the
five observation messages stamped t_k, then (lockstep) waits for ``/joint_commands`` stamped
t_k.  The node keeps the messages by stamp; a tick is computed for the complete set of a new
stamp (at least half a period after the last answered one) as soon as it is complete -- since a
set is only ever complete after the sim published its clock, computing on completion even before
the timer fires is the same rule as computing at the timer, made independent of the timer's phase.

``period`` is the control period [s] (the node's timer period) wherever it appears; a stamp is
*new* at least half a period after the last answered one.

:class:`ObservationGate` adds the lockstep protocol of :mod:`heeltoe_msgs_py.lockstep` (re-sends
answered from the cache, stale duplicates dropped, episode tags) on top: what the node does with
each message."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

from heeltoe_msgs_py.lockstep import ControllerLockstep, Verdict

MAX_PENDING_STAMPS = 50
OLD_EPISODE_LEAD_TICKS = 10  # after a time reset, non-joint-state messages this far ahead of it are the old episode's


class StampSets:
    """Sensor samples by stamp [ns] -> topic (see the module docstring)."""

    def __init__(self) -> None:
        self.sets: dict[int, dict[str, Any]] = {}  # stamp ns -> topic -> sample
        self.stamps: dict[int, Any] = {}  # stamp ns -> the stamp message (copied into the answer)
        self.last_stamp: dict[str, float] = {}  # topic -> newest fresh stamp [s]
        self.last_answered_ns: int | None = None
        self.last_js_ns: int | None = None  # newest /joint_states stamp
        self.old_episode_end_ns: int | None = None  # after a time reset: the old episode's last stamp

    def is_new(self, ns: int, period: float) -> bool:
        last = self.last_answered_ns
        return last is None or ns - last >= 0.5 * period * 1e9

    def is_older(self, ns: int, period: float) -> bool:
        """Older than the last answered stamp by more than half a period."""
        last = self.last_answered_ns
        return last is not None and ns < last - 0.5 * period * 1e9

    def joint_state_seen(self, ns: int) -> None:
        """A /joint_states stamped ``ns`` passed the lockstep check: past the old episode's stamps,
        the old episode is over."""
        if self.old_episode_end_ns is not None and ns > self.old_episode_end_ns:
            self.old_episode_end_ns = None

    def in_old_episode(self, ns: int, period: float) -> bool:
        """Whether a message (not /joint_states) stamped ``ns`` is in flight from before a sim reset:
        stamped ahead of the new episode, within the old one's.  Kept, it would complete a future
        tick of the new episode with old data (when that tick's /joint_states is read first)."""
        return self.old_episode_end_ns is not None and self.last_js_ns is not None and (
            self.last_js_ns + OLD_EPISODE_LEAD_TICKS * period * 1e9 < ns <= self.old_episode_end_ns
        )

    def add(self, topic: str, ns: int, stamp: Any, sample: Any, *, joint_states: bool, fresh: bool) -> dict[str, Any]:
        """Keep ``sample`` of ``topic`` stamped ``ns``; ``fresh``: it counts for the freshness check.
        Answers the set of ``ns`` (which holds ``sample``)."""
        if joint_states:
            self.last_js_ns = ns
        entry = self.sets.setdefault(ns, {})
        entry[topic] = sample
        if joint_states or ns not in self.stamps:
            self.stamps[ns] = stamp
        if fresh:
            self.last_stamp[topic] = ns * 1e-9
        if len(self.sets) > MAX_PENDING_STAMPS:
            # evict the sets farthest from the newest answered tick first: a burst of stamps far
            # in the future (or past) must not push the real, current observation sets out
            ref = self.last_answered_ns if self.last_answered_ns is not None else ns
            for old in sorted(self.sets, key=lambda k: -abs(k - ref))[: len(self.sets) - MAX_PENDING_STAMPS]:
                self.sets.pop(old, None)
                self.stamps.pop(old, None)
        return entry

    def complete_new(self, n_topics: int, period: float) -> list[int]:
        """The stamps of complete sets that are new."""
        return [ns for ns, e in self.sets.items() if len(e) == n_topics and self.is_new(ns, period)]

    def take(self, ns: int) -> tuple[dict[str, Any], Any]:
        """The set and stamp message of ``ns``, removed with every older set."""
        entry = self.sets.pop(ns)
        stamp = self.stamps.pop(ns)
        for old in [k for k in self.sets if k < ns]:
            self.sets.pop(old, None)
            self.stamps.pop(old, None)
        return entry, stamp

    def answer(self, ns: int, period: float) -> int:
        """``ns`` is answered: the number of ticks skipped since the last answered one."""
        missed = 0
        if self.last_answered_ns is not None:
            gap = (ns - self.last_answered_ns) * 1e-9 / period
            if gap > 1.5:
                missed = int(round(gap)) - 1
        self.last_answered_ns = ns
        return missed

    def new_episode(self, ns: int) -> None:
        """Stamps went back to ``ns`` (a sim reset): forget the old stamps; the new episode's
        messages kept aside before its /joint_states are its data, fresh (so the freshness check
        does not fault on them)."""
        self.old_episode_end_ns = self.last_js_ns
        self.last_answered_ns = None
        for old in [k for k in self.sets if k > ns]:
            self.sets.pop(old, None)
            self.stamps.pop(old, None)
        self.last_stamp.clear()
        for name in self.sets.get(ns, {}):
            self.last_stamp[name] = ns * 1e-9


class Admit(enum.Enum):
    """What the node does with one received observation message (:meth:`ObservationGate.admit`)."""

    RESEND = "resend"  # a re-send of the tick answered last: publish the cached answer again
    DROP = "drop"  # stale (older, this episode) or in flight from before a sim reset
    KEEP = "keep"  # keep it in its set (:meth:`ObservationGate.keep`)
    NEW_EPISODE = "new_episode"  # a sim reset: start a new episode, then keep it


class Next(enum.Enum):
    """What follows a kept message (:meth:`ObservationGate.keep`)."""

    WAIT = "wait"  # the set of its stamp is not complete (or not new)
    TICK = "tick"  # the set of a new stamp is complete: compute the tick
    HOLD = "hold"  # FAULT: answer the tick with the held command (a lockstep sim steps on)


@dataclass(frozen=True)
class Admission:
    """:meth:`ObservationGate.admit`'s answer: the action, the cached answer (RESEND), whether the
    message counts as fresh (KEEP; NEW_EPISODE: always) and the last answered stamp before a
    new episode [ns] (for the log)."""

    kind: Admit
    cached: Any = None
    fresh: bool = True
    last_answered_ns: int | None = None


class ObservationGate:
    """The controller node's side of the observation protocol, ROS-free: the sets by stamp
    (:class:`StampSets`) and the lockstep bookkeeping (:class:`heeltoe_msgs_py.lockstep.ControllerLockstep`)
    of ``n_topics`` sensor topics, ``joint_states`` the one that closes a tick's set.

    Per message: :meth:`admit` (lockstep verdict of a ``/joint_states``, old-episode filter of
    the others, reset detection), then -- after the node started the new episode
    (:meth:`new_episode`) if told so -- :meth:`keep` (store, and whether the tick is due).  Only
    the message that closes a tick (``/joint_states``, published last) starts a new episode (a sim
    reset); an older message of another topic is kept aside -- it may be the start of the new
    episode's first set -- but not taken as fresh data, so one late message neither aborts a
    walk nor trips the freshness check."""

    def __init__(self, n_topics: int, joint_states: str, period: float) -> None:
        self.sets = StampSets()
        self.lockstep: ControllerLockstep[Any] = ControllerLockstep(0.5 * period * 1e9)
        self.n_topics = n_topics
        self.joint_states = joint_states

    def admit(self, topic: str, ns: int, tag: str | None, period: float) -> Admission:
        """A message of ``topic`` stamped ``ns`` (``tag``: its episode, ``/joint_states`` only)."""
        sets, lock = self.sets, self.lockstep
        js = topic == self.joint_states
        new_episode = False
        if js:
            lock.half_period_ns = 0.5 * period * 1e9
            verdict = lock.classify(ns, tag)
            if verdict is Verdict.DUPLICATE:
                cached = lock.cached(ns)
                if cached is not None:  # a re-send of the tick answered last: the same answer again
                    lock.note(verdict, tag)
                    return Admission(Admit.RESEND, cached=cached)
            elif verdict is Verdict.STALE:  # an older observation of this episode (a late duplicate)
                lock.note(verdict, tag)
                return Admission(Admit.DROP)
            lock.note(verdict, tag)
            new_episode = verdict is Verdict.NEW_EPISODE and tag is not None
            sets.joint_state_seen(ns)
        elif sets.in_old_episode(ns, period):
            return Admission(Admit.DROP)  # in flight from before a sim reset
        older = sets.is_older(ns, period)
        if new_episode or (older and js):
            return Admission(Admit.NEW_EPISODE, last_answered_ns=sets.last_answered_ns)
        return Admission(Admit.KEEP, fresh=not older)

    def new_episode(self, ns: int) -> None:
        """Stamps went back to ``ns`` (a sim reset): forget the old stamps and the cached answer."""
        self.sets.new_episode(ns)
        self.lockstep.forget()

    def keep(self, topic: str, ns: int, stamp: Any, sample: Any, fresh: bool, period: float,
             fault: bool) -> Next:
        """Store an admitted message; ``fault``: the controller is in FAULT."""
        js = topic == self.joint_states
        entry = self.sets.add(topic, ns, stamp, sample, joint_states=js, fresh=fresh)
        if self.sets.is_new(ns, period):
            if len(entry) == self.n_topics:
                return Next.TICK
            if js and fault:
                return Next.HOLD
        return Next.WAIT

    def due(self, period: float) -> int | None:
        """At the timer: the newest complete new set's stamp, None if none is complete yet (in
        lockstep the /clock that fires the timer arrives before the sensor messages of its tick:
        the tick is then answered when the set completes)."""
        complete = self.sets.complete_new(self.n_topics, period)
        return max(complete) if complete else None

    def take(self, ns: int, period: float) -> tuple[dict[str, Any], Any, int]:
        """The tick ``ns`` is computed: (its set, its stamp message, ticks skipped since the last
        answered one -- a tick never answered shows up as a gap in the answered stamps)."""
        entry, stamp = self.sets.take(ns)
        return entry, stamp, self.sets.answer(ns, period)

    def hold(self, ns: int) -> Any:
        """FAULT: the tick ``ns`` is answered with the held command; its stamp message (None:
        not kept)."""
        stamp = self.sets.stamps.get(ns)
        if stamp is not None:
            self.sets.last_answered_ns = ns
        return stamp

    @property
    def episode(self) -> str:
        """The episode tag an answer carries (the observation's; "" untagged)."""
        return self.lockstep.episode or ""

    def answered(self, ns: int, answer: Any) -> None:
        """The answer to the tick ``ns`` is out (cached for re-sends)."""
        self.lockstep.answered(ns, answer)
