"""The sim node's stepping loop and its hand-over with the executor thread, ROS-free.

:class:`SimLoop` owns the world (a backend of :mod:`heeltoe_sim.engines` and the sensor pipeline
of :mod:`heeltoe_sim.realism`) and the node's ROS-free parts: the command slot (which command
steps a tick, :mod:`heeltoe_sim.command_slot`), the push schedule, the lockstep protocol's sim side
(:class:`heeltoe_msgs_py.lockstep.SimLockstep`), real-time pacing, the controller's presence and
the diagnostics clock.  One tick (:meth:`SimLoop.tick_once`, on the stepping thread): a requested
reset first (a fresh world at t = 0, a new episode); publish the observation of ``t_k``; choose
the command (lockstep: wait for the controller's answer to ``t_k``); apply the pushes due; step.

The executor thread hands commands (:meth:`SimLoop.offer_command`), pushes (:meth:`SimLoop.add_push`)
and reset requests (:meth:`SimLoop.reset`) over under one condition variable.  What needs ROS
comes in as :class:`SimPorts` (publishing, the graph's counts, the log, the node's parameters).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from heeltoe_model.robot import RobotParams
from heeltoe_msgs_py.lockstep import SimLockstep
from heeltoe_msgs_py.realtime import set_thread_priority, thread_policy
from heeltoe_msgs_py.types import JointCommand, Observation
from heeltoe_sim.command_slot import CommandSlot, LoopPorts, choose_command
from heeltoe_sim.controller_presence import ControllerPresence, Note, PublisherCount
from heeltoe_sim.engines import make_backend
from heeltoe_sim.pacer import Pacer
from heeltoe_sim.push_schedule import PushSchedule
from heeltoe_sim.realism import SensorPipeline, true_robot
from heeltoe_sim.realism_params import Realism
from heeltoe_sim.sim_diagnostics import DiagnosticsClock, diagnostic_values
from heeltoe_sim.sim_parameters import SimSettings, needs_rebuild

RESET_TIMEOUT = 10.0  # [s] wall: a reset request waits this long for the stepping thread


@dataclass(frozen=True)
class SimPorts:
    """What the loop asks the node for: publish a tick's observation (``publish(obs, episode)``,
    kept for re-sends) and re-send it, the number of ``/joint_commands`` publishers and of
    ``/joint_states`` readers, the log (a :class:`Note`; a warning), ``/diagnostics`` (level,
    message, values, sim time) and the realism parameters as they are now."""

    publish: Callable[[Observation, str], None]
    republish: Callable[[], None]
    count_publishers: Callable[[], int]
    count_readers: Callable[[], int]
    say: Callable[[Note | None], None]
    warn: Callable[[str], None]
    diagnostics: Callable[[str, str, dict[str, object], float], None]
    read_realism: Callable[[], Realism]


class SimLoop:
    """See the module docstring.  ``gui``: open the PyBullet GUI (read-only)."""

    def __init__(self, robot: RobotParams, settings: SimSettings, realism: Realism, gui: bool, ports: SimPorts,
                 thread_priority: int = 0) -> None:
        self.robot, self.settings, self.realism, self.gui, self.ports = robot, settings, realism, gui, ports
        # SCHED_FIFO for the stepping thread while it waits for a controller (heeltoe_msgs_py.realtime):
        # the lockstep's hand-overs without waiting for a core; never while it free-runs
        self.thread_priority = thread_priority
        self.fifo = False  # the stepping thread runs under SCHED_FIFO now
        self.priority_refused: str | None = None
        self.pending_rebuild = False
        # hand-over between the executor thread and the stepping thread: the command slot, the
        # push schedule and the reset request are read and written under cond
        self.cond = threading.Condition()
        self.stop = threading.Event()
        self.slot = CommandSlot()  # the awaited tick and its command (heeltoe_sim.command_slot)
        self.pushes = PushSchedule()
        self.reset_requested = False
        self.reset_done = threading.Event()
        # written by the loop thread only
        self.ticks = 0
        self.prev_tick_ns = -1  # stamp of the last stepped tick of this episode
        self.resets = 0
        self.presence = ControllerPresence()  # absent | present | gone, silent (/diagnostics "controller")
        self.cmd_publishers = PublisherCount(ports.count_publishers)
        self.diag = DiagnosticsClock(time.monotonic())
        self.pacer = Pacer(self.stop)
        # the lockstep protocol's sim side: episode tag, re-send schedule (heeltoe_msgs_py.lockstep)
        self.lock = SimLockstep(nonce=int.from_bytes(os.urandom(4), "little"))
        self.loop_ports = LoopPorts(self.cond, self.stop, lambda: self.reset_requested, self.cmd_publishers,
                                    ports.republish, lambda: self.maybe_diagnostics(self.obs), ports.say)
        self.backend = self._make_backend(settings)
        self.sensors = SensorPipeline(realism.sensors, self.backend.control_period)
        self.obs: Observation = self.sensors.reset(self.backend.reset())

    def _make_backend(self, s: SimSettings) -> Any:
        r = self.realism
        return make_backend(
            r.engine, true_robot(self.robot, r.mismatch), contact_stiffness=r.mismatch.contact_stiffness,
            contact_damping=r.mismatch.contact_damping, physics_rate_hz=s.physics_rate_hz,
            control_rate_hz=s.control_rate_hz, gui=self.gui,
            stand_height=s.stand_height, push_duration=s.push_duration,
        )

    # ---- executor thread -------------------------------------------------------------------------
    def apply_settings(self, new: SimSettings) -> bool:
        """New parameter values; whether the world must be rebuilt (applied at the next reset)."""
        with self.cond:
            rebuild = needs_rebuild(self.settings, new)
            self.settings = new
            self.pending_rebuild = self.pending_rebuild or rebuild
            self.cond.notify_all()
        return rebuild

    def refuse_command(self, reason: str) -> None:
        with self.cond:
            self.slot.refuse(reason)
            self.cond.notify_all()

    def offer_command(self, ns: int, tag: str | None, cmd: JointCommand) -> None:
        """A valid command stamped ``ns`` of episode ``tag``."""
        with self.cond:
            if self.slot.offer(ns, tag, self.lock.episode, cmd, self.settings.lockstep):
                self.cond.notify_all()

    def refuse_push(self) -> None:
        with self.cond:
            self.pushes.refused += 1

    def add_push(self, ns: int, force: np.ndarray, frame: str) -> str | None:
        """A push stamped ``ns`` in ``frame``; a warning to log, or None."""
        with self.cond:
            warning = self.pushes.add(ns, force, frame, self.slot.awaiting_ns)
            self.cond.notify_all()
        return warning

    def reset(self) -> bool:
        """Ask the stepping thread for a reset and wait for it (False: not within RESET_TIMEOUT)."""
        self.reset_done.clear()
        with self.cond:
            self.reset_requested = True
            self.cond.notify_all()
        return self.reset_done.wait(timeout=RESET_TIMEOUT)

    def controller_reachable(self) -> bool:
        """A controller publishes commands and our ``/joint_states`` reaches a reader."""
        return self.cmd_publishers() > 0 and self.ports.count_readers() > 0

    # ---- the stepping thread ---------------------------------------------------------------------
    def tick_once(self) -> None:
        with self.cond:
            do_reset = self.reset_requested
        if do_reset:
            self._do_reset()
        obs = self.obs
        ns = int(round(obs.t * 1e9))  # the stamp's nanoseconds (heeltoe_msgs_py.conversions.sec_to_stamp)
        # Decide before publishing whether this tick waits for the controller: only if it has a
        # /joint_commands publisher AND our /joint_states writer has matched a reader, so the
        # tick we are about to publish reaches it (reliable QoS) and can be answered.
        wait = self.settings.lockstep and self.controller_reachable()
        if self.thread_priority > 0 and wait != self.fifo and self.priority_refused is None:
            self._set_fifo(wait)
        with self.cond:
            self.slot.begin(ns)
        self.ports.publish(obs, self.lock.episode)
        self.lock.begin(ns, time.monotonic())
        self.maybe_diagnostics(obs)
        cmd = choose_command(obs.t, wait, self.settings, self.slot, self.presence, self.pacer, self.lock,
                             self.loop_ports)
        with self.cond:
            if self.reset_requested or self.stop.is_set():
                return
            tick_ns = self.slot.awaiting_ns
            due = self.pushes.take_due(tick_ns)
        for force in self.pushes.forces(due, self.prev_tick_ns, obs.base_orientation, obs.t, self.ports.warn):
            self.backend.push(force, self.settings.push_duration)
        self.prev_tick_ns = tick_ns
        self.obs = self.sensors.apply(self.backend.step(cmd))
        self.presence.commanded = self.presence.commanded or cmd is not None
        self.ticks += 1

    def _set_fifo(self, on: bool) -> None:
        """The stepping thread under SCHED_FIFO (``on``) or the normal scheduler; a refusal is logged once."""
        self.priority_refused = set_thread_priority(self.thread_priority if on else 0)
        if self.priority_refused:
            self.ports.warn(self.priority_refused)
        else:
            self.fifo = on

    def _do_reset(self) -> None:
        with self.cond:
            rebuild, self.pending_rebuild = self.pending_rebuild, False
            settings = self.settings
            self.reset_requested = False
            self.slot.reset()
            self.pushes.pending = []
            self.lock.reset()  # a new episode tag: the old episode's commands are stale
        realism = self.ports.read_realism()  # validated when set
        rebuild = rebuild or realism.engine != self.realism.engine or realism.mismatch != self.realism.mismatch
        self.realism = realism
        if rebuild:
            self.backend.close()
            self.backend = self._make_backend(settings)
        self.sensors = SensorPipeline(realism.sensors, self.backend.control_period)
        self.obs = self.sensors.reset(self.backend.reset())
        self.prev_tick_ns = -1
        self.presence.commanded = False
        self.resets += 1
        self.pacer.reset()
        self.cmd_publishers.recount()  # re-count the controller for the new episode's first tick
        self.reset_done.set()

    def maybe_diagnostics(self, obs: Observation) -> None:
        """Publish ``/diagnostics`` if due (on a change of what it says, else once per period)."""
        now = time.monotonic()
        s, presence, slot = self.settings, self.presence, self.slot
        level, message = presence.status(s.lockstep, s.real_time_factor)
        with self.cond:
            refused, last_refusal, stale = slot.refused, slot.last_refusal, slot.stale
        key = (level, message, refused, presence.timeouts, self.resets, self.pushes.applied, self.pushes.late)
        if not self.diag.due(key, now):
            return
        values = diagnostic_values(
            lockstep=s.lockstep, presence=presence, t=obs.t, ticks=self.ticks, achieved_rtf=self.diag.measure(now, obs.t),
            real_time_factor=s.real_time_factor, resends=self.lock.resends, episode=self.lock.episode,
            pushes=self.pushes, resets=self.resets, backend=self.backend, pending_rebuild=self.pending_rebuild,
            realism=self.realism, refused=refused, last_refusal=last_refusal, stale=stale)
        values["stepping_thread"] = thread_policy()  # its scheduling now: 'fifo N' or 'normal'
        self.ports.diagnostics(level, message, values, obs.t)
        self.diag.published(key, now)

    def close(self, thread: threading.Thread) -> None:
        """Stop the stepping ``thread`` and the physics."""
        self.stop.set()
        with self.cond:
            self.cond.notify_all()
        self.reset_done.set()
        thread.join(timeout=1.0)
        if not thread.is_alive():
            self.backend.close()
