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
*new* at least half a period after the last answered one."""

from __future__ import annotations

from typing import Any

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
