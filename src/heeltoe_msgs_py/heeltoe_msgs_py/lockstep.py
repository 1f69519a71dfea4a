"""The loss-free lockstep protocol between the sim and the controller (ROS-free).

One tick k (sim time t_k, stamp in integer nanoseconds):

1. the sim publishes the observation of t_k -- ``/clock``, odometry, IMU, both F/T wrenches and
   ``/joint_states`` last -- every message stamped t_k, and ``/joint_states`` tagged with the
   **episode** in ``header.frame_id`` (:func:`episode_tag`: a nonce drawn when the sim process
   starts, and the number of resets since; a reset starts a new episode);
2. the controller computes the tick once the set of t_k is complete and answers with
   ``/joint_commands`` stamped t_k, its ``frame_id`` the episode tag it answers;
3. the sim steps once it holds the command for (episode, t_k).  Until then it **re-sends the
   identical observation** of t_k every ``resend_interval`` (wall clock); after
   ``lockstep_timeout`` without an answer it holds its last command and steps anyway (a
   controller that is silent or gone).

The controller answers an observation it has answered already (same episode, same stamp: a
re-send, or a duplicate on the wire) with its **cached** command, without running the tick again
(idempotent, counted); an observation older than the last answered one of the same episode is
stale (a delayed duplicate) and ignored; a different episode tag is a new episode (a sim reset).
Untagged observations (an empty ``frame_id``: another publisher than the sim, e.g. a test's
stand-in) keep the rule that stamps going back start a new episode.  The sim takes only the
command for the tick it waits for, of its current episode (an untagged command is taken as of
the current episode); others are stale and counted.

So every loss is repaired by a re-send: a lost observation message (any of the five) or a lost
command; a duplicated or reordered message is answered idempotently or dropped as stale; a
reset in the middle of a tick makes every message of the old episode stale on both sides.  The
re-send is triggered by the wall clock but never changes a result: a re-sent observation is
bit-identical, and the controller's answer to it is the cached one.

:class:`SimLockstep` and :class:`ControllerLockstep` are the two sides' bookkeeping, used by
``heeltoe_sim.node`` and ``heeltoe_controller.node`` (thin adapters) and unit-tested in process
against a lossy link in ``test/heeltoe_msgs_py/test_lockstep.py``.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any, Generic, NamedTuple, TypeVar

EPISODE_PREFIX = "episode:"
RESEND_INTERVAL = 0.1  # [s] wall: default re-send interval of an unanswered observation
LOCKSTEP_TIMEOUT = 5.0  # [s] wall: default wait before the sim steps a tick on the held command

T = TypeVar("T")


class Stamp(NamedTuple):
    """A header stamp as integers (what a CDR decoder reads): seconds and nanoseconds."""

    sec: int
    nanosec: int


def stamp_ns(stamp: Any) -> int:
    """A ``builtin_interfaces/Time`` (anything with ``sec``, ``nanosec``) in integer nanoseconds
    (exact, for stamp matching)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def episode_tag(nonce: int, resets: int) -> str:
    """The ``frame_id`` tag of an episode: ``episode:<nonce hex>-<resets>``."""
    return f"{EPISODE_PREFIX}{nonce & 0xFFFFFFFF:08x}-{int(resets)}"


def parse_episode(frame_id: str) -> str | None:
    """The episode tag in a ``frame_id``, or ``None`` (untagged: empty or any other text)."""
    return frame_id if frame_id.startswith(EPISODE_PREFIX) and len(frame_id) > len(EPISODE_PREFIX) else None


class Verdict(enum.Enum):
    """What a received message is to its receiver."""

    TICK = "tick"  # the one awaited / a new tick: act on it
    DUPLICATE = "duplicate"  # already acted on (same episode and stamp): answer from the cache / ignore
    STALE = "stale"  # older, or another episode's: ignore (counted)
    NEW_EPISODE = "new_episode"  # controller: a sim reset; start over, then treat it as a tick


class Action(enum.Enum):
    WAIT = "wait"
    RESEND = "resend"
    TIMEOUT = "timeout"


@dataclass
class SimLockstep:
    """The sim's side: which (episode, stamp) it waits for, when to re-send, when to give up.

    Times are wall-clock seconds (``time.monotonic``) passed in by the caller.
    """

    nonce: int
    resend_interval: float = RESEND_INTERVAL
    timeout: float = LOCKSTEP_TIMEOUT
    resets: int = 0
    awaiting_ns: int = -1  # stamp of the tick waited for (-1: none)
    stepped_ns: int = -1  # stamp of the last tick stepped in this episode
    resends: int = 0
    stale: int = 0
    duplicates: int = 0
    timeouts: int = 0
    _t_begin: float = 0.0
    _next_resend: float = math.inf

    @property
    def episode(self) -> str:
        return episode_tag(self.nonce, self.resets)

    def reset(self) -> str:
        """A new episode (a world reset): every message of the old one is stale from now on."""
        self.resets += 1
        self.awaiting_ns = -1
        self.stepped_ns = -1
        self._next_resend = math.inf
        return self.episode

    def begin(self, stamp_ns: int, now: float) -> None:
        """The observation of ``stamp_ns`` has just been published: wait for its command."""
        self.awaiting_ns = stamp_ns
        self._t_begin = now
        self._next_resend = now + self.resend_interval

    def offer(self, stamp_ns: int, tag: str | None) -> Verdict:
        """A command stamped ``stamp_ns`` with episode ``tag`` arrived: TICK = take it for the awaited tick."""
        if tag is not None and tag != self.episode:
            self.stale += 1
            return Verdict.STALE
        if stamp_ns == self.awaiting_ns and self.awaiting_ns >= 0:
            self.awaiting_ns = -2  # answered: a second copy is a duplicate
            self.stepped_ns = stamp_ns
            return Verdict.TICK
        if stamp_ns == self.stepped_ns:
            self.duplicates += 1
            return Verdict.DUPLICATE
        self.stale += 1
        return Verdict.STALE

    def poll(self, now: float) -> tuple[Action, float]:
        """While the awaited command is missing: (WAIT, seconds), RESEND now, or TIMEOUT (hold)."""
        deadline = self._t_begin + self.timeout
        if now >= deadline:
            self.timeouts += 1
            self._next_resend = math.inf
            return Action.TIMEOUT, 0.0
        if now >= self._next_resend:
            self.resends += 1
            self._next_resend = now + self.resend_interval
            return Action.RESEND, 0.0
        return Action.WAIT, min(deadline, self._next_resend) - now


@dataclass
class ControllerLockstep(Generic[T]):
    """The controller's side: classify each observation and cache the answer of the last tick.

    ``half_period_ns``: stamps closer than this to the last answered one are the same tick.
    ``T`` is whatever the node publishes as its answer (a message); :meth:`answered` caches it.
    """

    half_period_ns: float
    episode: str | None = None
    last_ns: int | None = None  # stamp of the last answered tick of this episode
    duplicates: int = 0  # re-sent / duplicated observations answered from the cache
    stale: int = 0  # older observations of the same episode, ignored
    episodes: int = 0  # new episodes seen (tag changes or stamps going back)
    _answer: T | None = field(default=None, repr=False)

    def classify(self, stamp_ns: int, tag: str | None) -> Verdict:
        """The closing message (``/joint_states``) of an observation set arrived."""
        if tag is not None and self.episode is not None and tag != self.episode:
            return Verdict.NEW_EPISODE
        last = self.last_ns
        if last is None:
            return Verdict.TICK
        if abs(stamp_ns - last) < self.half_period_ns:
            return Verdict.DUPLICATE
        if stamp_ns < last:
            # same (tagged) episode: a delayed duplicate; untagged: a reset (the legacy rule)
            return Verdict.STALE if tag is not None and tag == self.episode else Verdict.NEW_EPISODE
        return Verdict.TICK

    def note(self, verdict: Verdict, tag: str | None) -> None:
        """Book-keep a verdict from :meth:`classify` (before acting on it)."""
        if verdict is Verdict.NEW_EPISODE:
            self.episodes += 1
            self.last_ns = None
            self._answer = None
        elif verdict is Verdict.DUPLICATE:
            self.duplicates += 1
        elif verdict is Verdict.STALE:
            self.stale += 1
        if verdict in (Verdict.NEW_EPISODE, Verdict.TICK):
            self.episode = tag  # None: untagged observations (the stamps-going-back rule)

    def answered(self, stamp_ns: int, answer: T) -> None:
        """The tick ``stamp_ns`` was answered with ``answer`` (kept for re-sends)."""
        self.last_ns = stamp_ns
        self._answer = answer

    def cached(self, stamp_ns: int) -> T | None:
        """The answer to re-send for a DUPLICATE of ``stamp_ns`` (None if that tick was not answered)."""
        if self.last_ns is None or abs(stamp_ns - self.last_ns) >= self.half_period_ns:
            return None
        return self._answer

    def forget(self) -> None:
        """A new episode detected by other means (the node's own rules): nothing answered yet."""
        self.last_ns = None
        self._answer = None
