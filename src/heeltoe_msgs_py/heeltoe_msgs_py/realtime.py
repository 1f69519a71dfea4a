"""Real-time scheduling of a node's lockstep thread, ROS-free (issue #13: the lockstep's latency).

A lockstep tick is a chain of hand-overs: the sim's stepping thread publishes the observation and
waits, the controller's sensor thread wakes, computes the tick and publishes the command, the sim
wakes and steps.  On a machine with fewer cores than runnable threads (2 cores, four processes
and the recorder here) every hand-over waits until the scheduler gives the woken thread a core;
under the normal policy (``SCHED_OTHER``) that waiting, not the work, is most of a tick.  A
thread under ``SCHED_FIFO`` runs as soon as it wakes.  ros2_control's controller manager does
the same for its update loop (its ``thread_priority``, 50 by default).

:func:`set_thread_priority` sets the *calling* thread's policy (Linux: ``sched_setscheduler(0,
...)`` applies to the calling thread only): 1-99 ``SCHED_FIFO`` at that priority, 0 the normal
policy.  Only threads that block between short bursts of work may run under it (the sensor loop,
the stepping thread while it waits for a controller): a FIFO thread that never blocks keeps its
core from every normal thread.  Without the privilege (``CAP_SYS_NICE`` / ``RLIMIT_RTPRIO``) or
off Linux it changes nothing and says why; the node logs it and runs as before.  Scheduling
changes *when* a thread runs, never what it computes: a lockstep walk is bit-identical either way.
"""

from __future__ import annotations

import os

MAX_PRIORITY = 99


def check_priority(priority: object) -> str | None:
    """Why ``priority`` is not a thread priority (an integer in [0, 99]), or None."""
    if isinstance(priority, bool) or not isinstance(priority, int) or not 0 <= priority <= MAX_PRIORITY:
        return f"thread_priority = {priority!r} must be an integer in [0, {MAX_PRIORITY}] (0: the normal scheduler)"
    return None


def set_thread_priority(priority: int) -> str | None:
    """The calling thread under ``SCHED_FIFO`` at ``priority`` (0: ``SCHED_OTHER``).  Returns None
    when set, else why not (the thread keeps its policy).  Raises ValueError on a bad priority."""
    why = check_priority(priority)
    if why:
        raise ValueError(why)
    if not hasattr(os, "sched_setscheduler"):
        return "real-time scheduling is not available on this platform"
    policy = os.SCHED_FIFO if priority > 0 else os.SCHED_OTHER
    try:
        os.sched_setscheduler(0, policy, os.sched_param(priority))
    except OSError as err:  # EPERM without CAP_SYS_NICE / RLIMIT_RTPRIO
        return f"SCHED_FIFO {priority} not permitted ({err.strerror}); the thread keeps the normal scheduler"
    return None


def thread_policy() -> str:
    """The calling thread's policy as text: ``fifo <priority>`` or ``normal``."""
    if not hasattr(os, "sched_getscheduler"):
        return "normal"
    if os.sched_getscheduler(0) == os.SCHED_FIFO:
        return f"fifo {os.sched_getparam(0).sched_priority}"
    return "normal"
