"""Faults during a walk of the real node processes: a dead planner, stalled sensors, a plan
arriving in FAULT or FALLEN, a dead controller, stop signals and a fall.

Each test starts its own processes and stops every one of them in a finalizer, whatever happens.

* :class:`WalkRig` starts ``sim_node``, ``planner_node`` and ``controller_node`` exactly as
  ``walk.py`` does (the ``config/*.yaml`` parameter files; ``control_rate_hz`` = the controller's
  ``rate_hz``, ``stand_height`` = the planner's ``trunk_height``, ``start_delay`` = SETTLE_S; short
  walks of ``n_steps`` 2), waits for readiness by graph counts and the controller's
  ``/diagnostics`` (never a fixed sleep), calls ``/heeltoe_sim/reset``, waits for the
  controller's first answer in the new episode and calls ``/heeltoe_controller/start`` (retried
  while refused, as walk.py does): one lockstep episode that starts walking at t = walk.py's
  ``SETTLE_S`` of sim time (planner kill / restart, controller kill, SIGINT / SIGTERM).
* :class:`FakeSim` runs the controller alone, the test playing the sim (``/clock`` and the five
  observation topics stamped per tick, ``/joint_states`` last; a robot standing still whatever
  is commanded), walking a 2-step plan published on plan topics private to the test (stalled
  sensors, a plan during FAULT, a plan while FALLEN).  Where the controller's plan tick matters
  it is read back from ``/heeltoe_controller/zmp_reference`` (the plan's ZMP moves ~2 mm a tick).
* The dead-controller and fall tests also run ``walk.py`` itself as a subprocess in this test
  session's ROS domain, so that the probe sees its nodes.

A SIGKILLed node stays in the DDS graph until the participant lease it announced runs out
(Fast DDS's default: 20 s; meanwhile the lockstep sim would step one tick per
``lockstep_timeout``, 5 s wall, saying "controller silent").  The node a test kills is therefore
started with a Fast DDS profile announcing a short lease (:data:`LEASE_S`, :func:`short_lease_env`;
walk.py's nodes in the walk.py kill test too): the sim sees the killed controller gone within a
few seconds, and no dead participant lingers into the next test.  Properties a node is known to
violate xfail with the defect (:func:`expect_or_known`).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")

from integration_support import (  # noqa: E402
    SENSOR_KEYS,
    Diag,
    FakeSim,
    expect_or_known,
    node_publishes,
    node_subscribes,
    plan_specs,
    sensor_specs,
    wait_until,
)
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from heeltoe_msgs_py import contract as C  # noqa: E402
from heeltoe_msgs_py.conversions import (  # noqa: E402
    arrays_to_imu,
    arrays_to_odometry,
)
from heeltoe_msgs_py.diagnostics import MESSAGE, diag_values  # noqa: E402
from heeltoe_msgs_py.lockstep import stamp_ns  # noqa: E402
from heeltoe_walk.constants import SETTLE_S  # noqa: E402 - walk.py's settle time
from heeltoe_walk.parameters import load_yaml_params  # noqa: E402
from heeltoe_walk.processes import NodeProcess, ProcessGroup  # noqa: E402

pytestmark = pytest.mark.timeout(300)

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"
NODES = {  # key -> (executable, node name, parameter file), as walk.py
    "sim": ("sim_node", C.NODE_SIM, CONFIG / "sim.yaml"),
    "planner": ("planner_node", C.NODE_PLANNER, CONFIG / "planner.yaml"),
    "controller": ("controller_node", C.NODE_CONTROLLER, CONFIG / "controller.yaml"),
}


N_STEPS = 2
UP_TIMEOUT = 60.0  # [s] wall: start-up, discovery, plan
WALK_TIMEOUT = 120.0  # [s] wall: one short lockstep walk
STOP_TIMEOUT = 2.0  # [s] wall: a node must exit this soon after SIGINT / SIGTERM
LEASE_S = 3  # [s] wall: the participant lease announced by the nodes a test kills (announced every 0.5 s)
# the probe's readers of the 200 Hz streams keep every sample: with the contract's depth 10 a
# slow moment of the (Python) probe, e.g. deserialising a 701-point plan, would lose commands
DEEP = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


# Defects found by these tests.  Each property goes through :func:`expect_or_known`: it xfails
# with the defect while it persists and fails once the property holds (set the marker to None
# then).  Fixed (issue #7): a walk paused by FAULT resumed sensor_timeout further along the plan
# (clear_fault shifted the plan start by the time since the FAULT was detected); a plan arriving
# while a walk was paused in FAULT, or while FALLEN, was taken (the walk restarted at plan tick
# -1 forever, resp. the held command jumped to the new plan's first sample).
CTRL_FAULT_RESUME_ISSUE: str | None = None
CTRL_PLAN_IN_FAULT_ISSUE: str | None = None
CTRL_PLAN_IN_FALLEN_ISSUE: str | None = None


# ---- helpers -----------------------------------------------------------------------------------
def short_lease_env(directory: Path) -> dict[str, str]:
    """Environment variables that make a node's Fast DDS participant announce a ``LEASE_S``
    lease (default participant profile, written to ``directory``): once the node is killed,
    the others drop it from the graph after that long instead of Fast DDS's 20 s."""
    path = directory / "fastdds_short_lease.xml"
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8" ?>\n'
        '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
        '  <participant profile_name="heeltoe_test_short_lease" is_default_profile="true">\n'
        '    <rtps><builtin><discovery_config>\n'
        f'      <leaseDuration><sec>{LEASE_S}</sec></leaseDuration>\n'
        '      <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>\n'
        '    </discovery_config></builtin></rtps>\n'
        '  </participant>\n'
        '</profiles>\n')
    return {"FASTRTPS_DEFAULT_PROFILES_FILE": str(path), "FASTDDS_DEFAULT_PROFILES_FILE": str(path)}


class WalkRig:
    """The three node processes of ``walk.py`` and the probe's view of them."""

    def __init__(self, probe: Any, domain_id: int, log_dir: Path, n_steps: int = N_STEPS,
                 short_lease: tuple[str, ...] = ()) -> None:
        self.probe = probe
        self.group = ProcessGroup(log_dir, domain_id=domain_id)
        self.short_lease = short_lease  # keys of the nodes started with a short DDS lease (to be killed)
        self.lease_env = short_lease_env(log_dir) if short_lease else {}
        self.params: dict[str, dict[str, Any]] = {"sim": {}, "planner": {"n_steps": n_steps}, "controller": {}}
        eff = {k: load_yaml_params(NODES[k][2], NODES[k][1]) for k in NODES}
        self.params["sim"]["control_rate_hz"] = float(eff["controller"].get("rate_hz", 200.0))
        self.params["sim"]["stand_height"] = float(eff["planner"].get("trunk_height", 0.55))
        self.params["controller"]["start_delay"] = SETTLE_S
        pl = eff["planner"] | self.params["planner"]
        self.duration = float(pl["start_time"]) + n_steps * float(pl["step_time"]) + float(pl["end_time"])  # [s] plan
        self.procs: dict[str, NodeProcess] = {}
        self.clock = probe.collect(C.TOPIC_CLOCK, Clock)
        self.diag = Diag(probe, qos=DEEP)
        self.commands = probe.collect(C.TOPIC_JOINT_COMMANDS, JointState, DEEP)
        self.plans = probe.collect(C.TOPIC_PLAN_JOINT_TRAJECTORY, JointTrajectory)

    # ---- processes ---------------------------------------------------------------------------------
    def start_node(self, key: str) -> NodeProcess:
        exe, name, yaml_path = NODES[key]
        env = self.group.env
        if key in self.short_lease:
            self.group.env = env | self.lease_env  # this process only
        try:
            proc = self.group.start(exe, name=name, params=self.params[key], params_files=[yaml_path])
        finally:
            self.group.env = env
        self.procs[key] = proc
        return proc

    def kill(self, key: str, sig: int = signal.SIGKILL, timeout: float = 5.0) -> int | None:
        """Send ``sig`` to one node (no longer expected alive); its exit code within ``timeout``."""
        proc = self.procs.pop(key)
        proc.signal(sig)
        return proc.wait(timeout)

    def assert_alive(self) -> None:
        for key, p in self.procs.items():
            assert p.alive(), f"{key} died (exit {p.returncode()}):\n{p.tail(30)}"

    def stop(self) -> None:
        self.group.stop_all(timeout=STOP_TIMEOUT)

    def tails(self) -> str:
        return "\n".join(f"----- {p.name} (exit {p.returncode()}) -----\n{p.tail(30)}" for p in self.group.procs)

    # ---- readiness, as walk.py ---------------------------------------------------------------------
    def controller_idle_with_plan(self, since: int = 0) -> bool:
        for m in reversed(list(self.diag.col.messages[since:])[-20:]):
            v = diag_values(m, C.NODE_CONTROLLER)
            if v is not None:
                return (v["state"] == "IDLE" and int(float(v.get("plan_samples", "0"))) > 0
                        and v.get("plan_pending") == "False")
        return False

    def sim_time(self) -> float:
        m = self.clock.last
        return -1.0 if m is None else stamp_ns(m.clock) * 1e-9

    def up(self) -> None:
        """Start the three nodes and wait until they are ready (graph counts, the plan taken)."""
        for key in ("sim", "planner", "controller"):
            self.start_node(key)
        p, a = self.probe, self.assert_alive
        wait_until(lambda: node_publishes(p, C.TOPIC_PLAN_JOINT_TRAJECTORY.name, C.NODE_PLANNER), UP_TIMEOUT, "planner topics", a)
        wait_until(lambda: node_publishes(p, C.TOPIC_JOINT_STATES.name, C.NODE_SIM), UP_TIMEOUT, "sim /joint_states", a)
        wait_until(lambda: node_subscribes(p, C.TOPIC_JOINT_STATES.name, C.NODE_CONTROLLER), UP_TIMEOUT,
                   "controller subscribed to /joint_states", a)
        wait_until(lambda: node_publishes(p, C.TOPIC_JOINT_COMMANDS.name, C.NODE_CONTROLLER), UP_TIMEOUT,
                   "controller /joint_commands", a)
        wait_until(lambda: node_subscribes(p, C.TOPIC_JOINT_COMMANDS.name, C.NODE_SIM), UP_TIMEOUT,
                   "sim subscribed to /joint_commands", a)
        wait_until(self.controller_idle_with_plan, UP_TIMEOUT, "controller IDLE with the plan", a)

    def start_episode(self) -> None:
        """As walk.py: the controller's ``autostart`` (with ``start_delay`` = SETTLE_S every episode
        starts walking at exactly that tick, whenever the wall clock lets the messages arrive),
        ``/heeltoe_sim/reset``, then the controller's first answer in the new episode.  (A
        ``/heeltoe_controller/start`` call takes effect when it arrives: the lockstep sim, running as
        fast as the machine allows, was seen at t = 3.3 s by then, and the episode walked 0.3 s late.)"""
        if not self.params["controller"].get("autostart"):
            res = self.probe.set_parameters(C.NODE_CONTROLLER, {"autostart": True})
            assert all(r.successful for r in res), [r.reason for r in res]
            self.params["controller"]["autostart"] = True  # a restarted controller autostarts too
        # Reset until the sim says it waits for the controller from the new episode's first tick:
        # a reset while the sim still free-runs (its graph view not yet showing the controller's
        # endpoints) made the first ticks wall-clock dependent -- the episode then walked 45 ms late.
        deadline = time.monotonic() + UP_TIMEOUT
        while True:
            res = self.probe.call_trigger(C.SERVICE_RESET, timeout=10.0)  # retried if unanswered
            assert res.success, res.message
            if "lockstep with the controller from the first tick" in res.message:
                break
            assert time.monotonic() < deadline, f"the sim never stepped in lockstep after a reset: {res.message}"
            self.assert_alive()
            time.sleep(0.2)
        mark = len(self.commands.messages)
        wait_until(lambda: any(stamp_ns(m.header.stamp) * 1e-9 < SETTLE_S for m in self.commands.messages[mark:]),
                   UP_TIMEOUT, "the controller answering the new episode", self.assert_alive)

    def wait_state(self, state: str, timeout: float = WALK_TIMEOUT, since: int = 0) -> dict[str, str]:
        return self.diag.wait(lambda v: v["state"] in (state, "FALLEN"), timeout, node=C.NODE_CONTROLLER, alive=self.assert_alive,
                              since=since)

    def wait_commands_until(self, t: float, timeout: float = WALK_TIMEOUT) -> None:
        """Until the probe has this episode's /joint_commands answering tick ``t`` [s] or later."""
        def done() -> bool:
            msgs = episode_commands(list(self.commands.messages))
            return bool(msgs) and max(stamp_ns(m.header.stamp) for m in msgs[-50:]) * 1e-9 >= t - 1e-6

        wait_until(done, timeout, f"/joint_commands for t = {t} s", self.assert_alive)

    def wait_sim_time(self, t: float, timeout: float = WALK_TIMEOUT) -> None:
        wait_until(lambda: self.sim_time() >= t, timeout, f"sim time {t} s", self.assert_alive)


@pytest.fixture
def make_rig(request: pytest.FixtureRequest, probe: Any, domain_id: int, tmp_path: Path) -> Callable[..., WalkRig]:
    """``make_rig(n_steps, short_lease)``: a :class:`WalkRig`, stopped in the finalizer (log tails
    on failure)."""
    rigs: list[WalkRig] = []

    def fin() -> None:
        for r in rigs:
            r.stop()
        failed = getattr(request.node, "rep_call", None)
        if failed is not None and failed.failed:
            for r in rigs:
                print(r.tails())

    request.addfinalizer(fin)

    def make(n_steps: int = N_STEPS, short_lease: tuple[str, ...] = ()) -> WalkRig:
        log_dir = tmp_path / f"logs{len(rigs)}"
        log_dir.mkdir(parents=True, exist_ok=True)
        r = WalkRig(probe, domain_id, log_dir, n_steps, short_lease)
        rigs.append(r)
        return r

    return make


def episode_commands(msgs: list[JointState]) -> list[JointState]:
    """The messages (commands or joint states) of the last episode: those after the last time the
    stamps went back by more than 0.25 s (a reset; the probe's two callback threads may swap
    neighbouring messages)."""
    start, top = 0, -1
    for i, m in enumerate(msgs):
        ns = stamp_ns(m.header.stamp)
        if ns < top - 250_000_000:
            start = i
            top = ns
        top = max(top, ns)
    return msgs[start:]


def by_stamp(msgs: list[JointState]) -> dict[int, tuple[tuple[float, ...], tuple[float, ...]]]:
    return {stamp_ns(m.header.stamp): (tuple(m.position), tuple(m.velocity)) for m in msgs}


def trajectory_key(msg: JointTrajectory) -> tuple[Any, ...]:
    return (tuple(msg.joint_names),
            tuple((tuple(p.positions), tuple(p.velocities), p.time_from_start.sec, p.time_from_start.nanosec)
                  for p in msg.points))


# ---- a. the planner dies mid-walk ------------------------------------------------------------------
# (Once an xfail: the reference episode walked 45 ms late when the rig's reset came while the sim
# still free-ran; start_episode now resets until the sim waits for the controller from tick 0, and
# the controller counts start_delay from the episode's first observation.)
def test_planner_killed_mid_walk_changes_nothing_and_comes_back_with_the_same_plan(make_rig: Callable[..., WalkRig]) -> None:
    """SIGKILL to the planner mid-walk and a restart: the walk completes (DONE) with commands
    bit-identical to an undisturbed episode of the same rig, the restarted planner publishes the
    same JointTrajectory, and the controller takes it only after the walk (plans_taken stays
    while WALKING, the plan waits as pending)."""
    # 8 steps (9.5 s of plan, ~7 s wall): the walk outlasts the planner's restart (~2.5 s wall to
    # plan, then the controller converts it) also on a loaded machine (4 steps, 5.5 s, did not always)
    rig = make_rig(8, short_lease=("planner",))
    rig.up()
    t_end = SETTLE_S + rig.duration  # [s] sim time of the plan's last sample
    # episode 1: undisturbed
    rig.start_episode()
    m1 = rig.diag.mark()
    rig.wait_state("WALKING", since=m1)
    end1 = rig.wait_state("DONE", since=m1)
    rig.wait_commands_until(t_end)
    ref = by_stamp(episode_commands(list(rig.commands.messages)))
    rig.commands.clear()
    assert len(rig.plans.messages) == 1
    plan1 = trajectory_key(rig.plans.messages[0])
    # episode 2: the planner is killed and restarted while the controller walks
    rig.start_episode()
    m2 = rig.diag.mark()
    walking = rig.wait_state("WALKING", since=m2)
    assert walking["state"] == "WALKING", walking
    taken_before = walking["plans_taken"]
    assert rig.kill("planner") == -signal.SIGKILL
    rig.start_node("planner")
    end2 = rig.wait_state("DONE", since=m2)
    plans_at_done = len(rig.plans.messages)
    wait_until(lambda: len(rig.plans.messages) >= 2, UP_TIMEOUT, "the restarted planner's plan", rig.assert_alive)
    rig.wait_commands_until(t_end)
    assert trajectory_key(rig.plans.messages[-1]) == plan1, "the restarted planner published a different plan"
    # no glitch: tick for tick the same commands as the undisturbed episode while walking (up to
    # its first command at rest, DONE or FALLEN: the pending plan is taken then, DONE -> IDLE by
    # design; a plan taken while FALLEN is a later test's)
    got = by_stamp(episode_commands(list(rig.commands.messages)))
    common = sorted(s for s in ref if s <= int(t_end * 1e9))
    missing = [s for s in common if s not in got]
    assert not missing, f"{len(missing)} ticks of the reference episode not answered, first at {missing[0] * 1e-9:.3f} s"
    t_rest = next((s for s in common if s > int(SETTLE_S * 1e9) and not any(ref[s][1])), common[-1])
    diff = [s for s in common if s < t_rest and got[s] != ref[s]]
    if diff:
        s = diff[0]
        dq = float(np.max(np.abs(np.subtract(got[s][0], ref[s][0]))))
        pytest.fail(f"{len(diff)} commands differ from the undisturbed episode, first at t = {s * 1e-9:.3f} s "
                    f"by {dq:.3g} rad (ends: {end1['state']} / {end2['state']})")
    assert end2["state"] == end1["state"], (end1, end2)
    # no plan change accepted while walking
    statuses = rig.diag.all(C.NODE_CONTROLLER, since=m2)
    during = statuses[next(i for i, v in enumerate(statuses) if v["state"] == "WALKING"):statuses.index(end2)]
    assert [v["state"] for v in during if v["state"] != "WALKING"] == [], "the walk was interrupted"
    assert all(v["plans_taken"] == taken_before for v in during), [v["plans_taken"] for v in during]
    assert all(v["plan_status"] == "new plan refused while WALKING" for v in during if v["plan_pending"] == "True")
    assert end2["plans_taken"] == taken_before, end2
    assert end1["state"] == "DONE", (
        f"the undisturbed walk did not complete either ({end1['state']}: {end1['reason']}): the gait fails, "
        "not the fault handling; the properties above held")
    # the status published on WALKING -> DONE: the new plan was there during the walk, not taken
    assert end2["plan_pending"] == "True", (
        f"the restarted planner's plan reached the controller only after the walk (the restart took longer "
        f"than the walk: {plans_at_done} plan(s) seen by the probe at DONE): {end2}")
    v = rig.diag.wait(lambda v: v["plan_pending"] == "False" and v["plans_taken"] != taken_before,
                      UP_TIMEOUT, node=C.NODE_CONTROLLER, alive=rig.assert_alive, since=m2)
    assert v["state"] == "IDLE", v  # taken after the walk (DONE -> IDLE with a new plan)


# ---- b. a stalled sensor stream (the controller alone; the test plays the sim) --------------------
PLAN_SPECS = plan_specs()
SENSOR_SPECS = sensor_specs()
CTRL_DT = 0.005  # [s] config/controller.yaml rate_hz 200
STALL_S = 0.100  # [s] sim time without sensor data (config/controller.yaml sensor_timeout 0.05 s)


@dataclass
class WalkingController:
    """controller_node alone, walking a 2-step plan 0.45 s in, fed by :class:`FakeSim`."""

    proc: NodeProcess
    sim: FakeSim
    plan: Any
    msgs: tuple[Any, Any, Any]  # JointTrajectory, ZMP Path, COM Path
    last: JointState  # the last command before the test's fault

    def plan_tick(self, ns: int) -> int:
        """The plan tick k of the answer to tick ``ns``: where the plan's ZMP is the published reference."""
        # the reference is stamped with the tick's time as a float: within a microsecond of ns
        m = self.sim.zmp_ref.wait_for(1, 5.0, lambda m: abs(stamp_ns(m.header.stamp) - ns) < 1000)[-1]
        return int(np.argmin(np.hypot(self.plan.zmp[:, 0] - m.point.x, self.plan.zmp[:, 1] - m.point.y)))

    def publish_plan(self) -> None:
        traj, zmp, com = self.msgs
        self.sim.plan_pub["zmp"].publish(zmp)
        self.sim.plan_pub["com"].publish(com)
        self.sim.plan_pub["traj"].publish(traj)


@pytest.fixture
def walking_controller(probe: Any, domain_id: int, tmp_path: Path, request: pytest.FixtureRequest) -> WalkingController:
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.plan import make_plan
    from heeltoe_planner.plan_topics import plan_messages

    plan = make_plan(WalkParams(n_steps=2), load_robot(), whole_body=False)
    traj, zmp, com, _ = plan_messages(plan)
    # the latched plan inputs on topics of this test only (nothing latched leaks to other tests)
    private = f"/heeltoe_test_faults_{tmp_path.name}"
    plan_topics = {key: f"{private}/{spec.name.rsplit('/', 1)[-1]}" for key, (spec, _) in PLAN_SPECS.items()}
    remaps = [a for key, (spec, _) in PLAN_SPECS.items() for a in ("-r", f"{spec.name}:={plan_topics[key]}")]
    group = ProcessGroup(tmp_path / "logs", domain_id=domain_id)

    def fin() -> None:
        group.stop_all(timeout=STOP_TIMEOUT)
        failed = getattr(request.node, "rep_call", None)
        if failed is not None and failed.failed:
            print(proc.tail(30))

    request.addfinalizer(fin)
    # the plan's trunk is the three-mass one (no whole-body pass, to keep the fixture fast): the
    # controller must be told, or it refuses the plan as contradicting its plan_zmp_model
    proc = group.start("controller_node", params={"plan_zmp_model": "three_mass"},
                       params_files=[NODES["controller"][2]], extra_args=remaps)
    probe.wait_for_node(C.NODE_CONTROLLER, timeout=UP_TIMEOUT)
    probe.wait_for_publishers(C.TOPIC_JOINT_COMMANDS.name, timeout=UP_TIMEOUT)
    sim = FakeSim(probe, plan.q[0], plan_topics, t0=10.0, dt=CTRL_DT, qos=DEEP)
    wc = WalkingController(proc, sim, plan, (traj, zmp, com), JointState())
    wc.publish_plan()
    sim.step_until(lambda v: v["plans_taken"] == "1" and v["plan_pending"] == "False" and v["state"] == "IDLE")
    res = probe.call_trigger(C.SERVICE_START)
    assert res.success, res.message
    sim.step_until(lambda v: v["state"] == "WALKING")
    # 0.45 s in: the ZMP reference moves 2-3 mm per tick (heel of the right foot -> the left) and
    # has not been there before (x < 0), so its position names the plan tick
    for _ in range(int(round(0.45 / CTRL_DT))):
        wc.last = sim.step()
    return wc


@pytest.mark.parametrize("stalled", ["all", "wl"], ids=["all_sensors", "l_ankle_ft"])
def test_stalled_sensors_fault_hold_and_resume_where_they_paused(stalled: str, walking_controller: WalkingController) -> None:
    """Walking, 100 ms of sim time (> sensor_timeout 50 ms) without sensor data while /clock
    advances (all five streams, or only /l_ankle_ft/wrench): the controller goes FAULT naming
    the stale topic, answers any tick meanwhile with the held command (the last one, at rest),
    and when the data returns it walks on from the plan tick where it paused (the ZMP reference
    continues from the last one before the stall; the command does not jump)."""
    wc = walking_controller
    sim, last, plan_tick, proc = wc.sim, wc.last, wc.plan_tick, wc.proc
    k_before = plan_tick(stamp_ns(last.header.stamp))
    mark = sim.diag.mark()
    n_cmds = len(sim.commands.messages)
    skip = SENSOR_KEYS if stalled == "all" else (stalled,)
    for _ in range(int(round(STALL_S / CTRL_DT))):  # the stall, paced like a real-time sim
        sim.tick(skip)
        time.sleep(CTRL_DT)
    fault = sim.diag.wait(lambda v: v["state"] != "WALKING", 10.0, since=mark)
    assert fault["state"] == "FAULT", fault
    stale_topic = SENSOR_SPECS["wl"][0].name if stalled == "wl" else C.TOPIC_JOINT_STATES.name
    assert "stale" in fault["reason"] and stale_topic in fault["reason"], fault["reason"]
    held = list(sim.commands.messages[n_cmds:])
    if stalled == "wl":  # /joint_states kept coming: ticks answered in FAULT hold the last command, at rest
        assert held, "no tick answered during the stall"
        for m in held:
            assert np.array_equal(m.position, last.position) and not np.any(np.asarray(m.velocity)), (
                f"a command during the stall (t = {stamp_ns(m.header.stamp) * 1e-9:.3f} s) is not the held one")
    else:
        assert not held, "commands without observations"
    ns = sim.tick()
    first = sim.answer(ns)
    v = sim.step_until(lambda v: v["state"] != "FAULT", timeout=10.0)
    assert v["state"] == "WALKING", v
    k_after = plan_tick(ns)
    jump = float(np.max(np.abs(np.subtract(first.position, last.position))))
    assert proc.alive()
    expect_or_known(k_after - k_before <= 2, CTRL_FAULT_RESUME_ISSUE,
                    f"plan tick {k_before} before the stall, {k_after} after it "
                    f"({(k_after - k_before - 1) * CTRL_DT * 1e3:.0f} ms skipped; command jump {jump:.3f} rad)")


def test_a_plan_arriving_during_a_fault_mid_walk_waits_for_the_end_of_the_walk(walking_controller: WalkingController) -> None:
    """A new plan published while a walk is paused in FAULT (stalled sensors) is not taken
    (plans_taken stays, it waits as pending): when the data returns the walk goes on beyond the
    plan tick where it paused and reaches DONE; the plan is taken after that."""
    wc = walking_controller
    sim = wc.sim
    k_before = wc.plan_tick(stamp_ns(wc.last.header.stamp))
    before = sim.diag.last(C.NODE_CONTROLLER)
    assert before is not None
    mark = sim.diag.mark()
    for _ in range(int(round(STALL_S / CTRL_DT))):
        sim.tick(SENSOR_KEYS)
        time.sleep(CTRL_DT)
    assert sim.diag.wait(lambda v: v["state"] != "WALKING", 10.0, since=mark)["state"] == "FAULT"
    wc.publish_plan()  # the same plan again: a new message, so a new reference

    def converted(v: dict[str, str]) -> bool:
        return v["plan_pending"] == "True" or v["plans_taken"] != before["plans_taken"]

    deadline = time.monotonic() + 10.0  # the clock goes on (sensors still stalled) until the plan is in
    while not any(converted(v) for v in sim.diag.all(C.NODE_CONTROLLER, since=mark)):
        assert time.monotonic() < deadline, f"the plan was neither taken nor pending: {sim.diag.last(C.NODE_CONTROLLER)}"
        sim.tick(SENSOR_KEYS)
        time.sleep(CTRL_DT)
    in_fault = next(v for v in sim.diag.all(C.NODE_CONTROLLER, since=mark) if converted(v))
    ns = sim.tick()
    sim.answer(ns)
    v = sim.step_until(lambda v: v["state"] != "FAULT", timeout=10.0)
    k_after = wc.plan_tick(ns)
    expect_or_known(in_fault["plans_taken"] == before["plans_taken"], CTRL_PLAN_IN_FAULT_ISSUE,
                    f"taken during the FAULT; after it the controller is {v['state']} at plan tick {k_after} "
                    f"(paused at {k_before})")
    assert v["state"] == "WALKING" and k_after > k_before, (v["state"], k_before, k_after)
    assert in_fault["plan_status"] == "new plan refused while FAULT (walk paused)", in_fault
    assert int(in_fault["plans_refused"]) == int(before["plans_refused"]) + 1, (before, in_fault)
    done = sim.step_until(lambda v: v["state"] != "WALKING", timeout=WALK_TIMEOUT)
    assert done["state"] == "DONE", done
    sim.step_until(lambda v: v["plans_taken"] != before["plans_taken"] and v["plan_pending"] == "False")


def test_a_plan_arriving_while_fallen_does_not_change_the_held_command(walking_controller: WalkingController) -> None:
    """Walking, the trunk pitched 20 deg (> fall_tilt 15 deg) in odom and IMU: the controller
    latches FALLEN and holds its last command at rest; a new plan published then does not change
    the held command (nor the state).

    The IMU is consistent with the fall: its gyro reads the 20 deg rotation during the tick in
    which it happens (then 0).  (Once it read 0 throughout, which only ground truth could ignore:
    the trunk state estimator, the shipped ``trunk_state_source``, propagates its orientation
    with the gyro and is pulled to the IMU's orientation output with tau = 0.1 s, so a
    jump the gyro never saw crossed 15 deg only ~28 ticks later, and the held command was that
    later one, not the last before the fall.)"""
    from heeltoe_model.rotations import quat_from_pitch

    wc = walking_controller
    sim = wc.sim
    pitch = math.radians(20.0)
    tilted = quat_from_pitch(pitch)
    t_fall: list[float] = []  # the stamp of the first tilted tick

    def message(key: str, t: float) -> Any:
        if key == "odom":
            return arrays_to_odometry(t, [0.0, 0.0, 0.55], tilted, [0, 0, 0], [0, 0, 0])
        if key == "imu":
            if not t_fall:
                t_fall.append(t)
            rate = pitch / CTRL_DT if abs(t - t_fall[0]) < 1e-9 else 0.0  # about base_link y
            return arrays_to_imu(t, tilted, [0, rate, 0], [0, 0, 9.81])
        return FakeSim.message(sim, key, t)

    sim.message = message  # type: ignore[method-assign]  # the robot has fallen over
    fallen = sim.step_until(lambda v: v["state"] != "WALKING", timeout=10.0)
    assert fallen["state"] == "FALLEN" and "tilt" in fallen["reason"], fallen
    held = [sim.step() for _ in range(5)]
    assert all(np.array_equal(m.position, wc.last.position) and not np.any(m.velocity) for m in held), \
        "the FALLEN command is not the last one at rest"
    wc.publish_plan()
    v = sim.step_until(lambda v: v["plan_pending"] == "True" or v["plans_taken"] != fallen["plans_taken"], timeout=10.0)
    after = [sim.step() for _ in range(5)]
    assert sim.diag.wait(lambda v: True, 5.0, since=sim.diag.mark())["state"] == "FALLEN"
    jump = max(float(np.max(np.abs(np.subtract(m.position, wc.last.position)))) for m in after)
    expect_or_known(jump == 0.0 and not any(np.any(m.velocity) for m in after), CTRL_PLAN_IN_FALLEN_ISSUE,
                    f"plans_taken {fallen['plans_taken']} -> {v['plans_taken']}, held command moved by {jump:.3f} rad")
    assert v["plans_taken"] == fallen["plans_taken"] and v["plan_status"] == "new plan refused while FALLEN", v
    assert int(v["plans_refused"]) == int(fallen["plans_refused"]) + 1, (fallen, v)


# ---- c. the controller dies mid-walk ----------------------------------------------------------------
SIM_SILENT = "controller silent: holding last command"
SIM_GONE = "controller gone: holding last command"
DDS_LEASE_TIMEOUT = 30.0  # [s] wall: the sim drops the killed controller after its lease (LEASE_S)


def test_sim_holds_the_last_command_when_the_controller_is_killed(make_rig: Callable[..., WalkRig], probe: Any) -> None:
    """SIGKILL to the controller while walking: the sim's /diagnostics says it holds the last
    command (first 'controller silent', once DDS drops the dead participant 'controller gone'),
    it keeps stepping, and /joint_states stays at the controller's last /joint_commands."""
    rig = make_rig(short_lease=("controller",))
    joint_states = probe.collect(C.TOPIC_JOINT_STATES, JointState, DEEP)
    rig.up()
    rig.start_episode()
    m = rig.diag.mark()
    assert rig.wait_state("WALKING", since=m)["state"] == "WALKING"
    rig.wait_sim_time(SETTLE_S + 0.2)
    mark = rig.diag.mark()
    assert rig.kill("controller") == -signal.SIGKILL
    silent = rig.diag.wait(lambda v: v[MESSAGE].startswith((SIM_SILENT, SIM_GONE)), 10.0, node=C.NODE_SIM,
                           alive=rig.assert_alive, since=mark)
    assert silent["holding"] == "True", silent
    gone = rig.diag.wait(lambda v: v[MESSAGE].startswith(SIM_GONE), DDS_LEASE_TIMEOUT, node=C.NODE_SIM,
                         alive=rig.assert_alive, since=mark)
    assert gone["holding"] == "True" and gone["controller"] == "gone", gone
    # the controller's last two commands (the probe may have missed the very last one the sim got)
    last = sorted(episode_commands(list(rig.commands.messages)), key=lambda m: stamp_ns(m.header.stamp))[-2:]
    t_gone = rig.sim_time()
    rig.wait_sim_time(t_gone + 1.0, timeout=30.0)  # the sim free-runs (real time) on the held command

    def states_after() -> list[Any]:
        return [m for m in episode_commands(list(joint_states.messages)) if stamp_ns(m.header.stamp) * 1e-9 > t_gone + 0.5]

    # /joint_states (reliable, deep queue) may trail /clock (best effort, depth 1) in the probe's
    # executor on a loaded machine: wait for the samples themselves, not for the clock
    deadline = time.monotonic() + 30.0
    while not (after := states_after()) and time.monotonic() < deadline:
        rig.assert_alive()
        time.sleep(0.05)
    got = list(joint_states.messages)
    assert after, (f"no /joint_states after the controller was gone (t_gone = {t_gone:.3f} s, clock at "
                   f"{rig.sim_time():.3f} s; {len(got)} received, {len(episode_commands(got))} in the episode, "
                   f"last stamps {[round(stamp_ns(m.header.stamp) * 1e-9, 3) for m in got[-5:]]})")
    err = min(max(float(np.max(np.abs(np.subtract(m.position, c.position)))) for m in after) for c in last)
    assert err < 0.01, f"/joint_states left the last command by {err:.4f} rad"


def _walk_env(domain_id: int, extra: dict[str, str] | None = None) -> dict[str, str]:
    env = dict(os.environ) | (extra or {})
    env["HEELTOE_DOMAIN_ID"] = str(domain_id)
    return env


def walk_cmd(*args: str) -> list[str]:
    return [sys.executable, str(ROOT / "walk.py"), *args]


def children(pid: int) -> list[tuple[int, str]]:
    """(pid, command line) of the live child processes of ``pid`` (from /proc/<pid>/stat's ppid)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid == pid:
                out.append((int(entry.name), (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()))
        except (OSError, ValueError, IndexError):
            continue
    return out


@pytest.fixture
def walk_proc(request: pytest.FixtureRequest) -> Callable[..., subprocess.Popen[str]]:
    """``walk_proc(*args)``: walk.py started as a subprocess; killed (with its nodes) at teardown."""
    procs: list[subprocess.Popen[str]] = []

    def fin() -> None:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)  # walk.py stops its nodes on SIGINT
                try:
                    p.wait(15.0)
                except subprocess.TimeoutExpired:
                    for pid, _ in children(p.pid):
                        try:
                            os.killpg(pid, signal.SIGKILL)
                        except (ProcessLookupError, PermissionError):
                            pass
                    p.kill()
                    p.wait(5.0)

    request.addfinalizer(fin)

    def start(*args: str, domain_id: int, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
        p = subprocess.Popen(walk_cmd(*args), env=_walk_env(domain_id, env), cwd=ROOT, text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        procs.append(p)
        return p

    return start



def test_walk_py_names_the_controller_when_it_is_killed(walk_proc: Callable[..., subprocess.Popen[str]], probe: Any,
                                                         domain_id: int, tmp_path: Path) -> None:
    """walk.py, its controller_node killed (SIGKILL) while WALKING: walk.py exits non-zero and its
    last line says that heeltoe_controller died."""
    diag = Diag(probe, qos=DEEP)
    walk = walk_proc("--steps", str(N_STEPS), "--no-compare", "--no-gif", "--quiet", "--no-record",
                     "--out", str(tmp_path / "runs"), domain_id=domain_id,
                     env=short_lease_env(tmp_path))  # its nodes (the controller is killed) leave the graph soon

    def walk_alive() -> None:
        assert walk.poll() is None, f"walk.py ended before walking ({walk.returncode}): {walk.communicate()[0][-2000:]}"

    diag.wait(lambda v: v["state"] == "WALKING", UP_TIMEOUT + WALK_TIMEOUT, node=C.NODE_CONTROLLER, alive=walk_alive)
    ctrl = [pid for pid, cmd in children(walk.pid) if "controller_node" in cmd]
    assert len(ctrl) == 1, children(walk.pid)
    os.kill(ctrl[0], signal.SIGKILL)
    out, err = walk.communicate(timeout=60.0)
    assert walk.returncode != 0, out
    last = out.strip().splitlines()[-1]
    assert last.startswith("walk FAILED") and C.NODE_CONTROLLER in last and "died" in last, last
    summary = json.loads(((tmp_path / "runs" / "latest").resolve() / "summary.json").read_text())
    assert summary["walks"]["heel_toe"]["exit_codes"][C.NODE_CONTROLLER] == -signal.SIGKILL, summary["walks"]


# ---- d. stop signals while walking --------------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_every_node_stops_cleanly_on_a_signal_while_walking(sig: int, make_rig: Callable[..., WalkRig]) -> None:
    """While the controller walks, SIGINT (resp. SIGTERM) to each node in turn (controller,
    sim, planner; the others still running) makes it exit with code 0 within 2 s."""
    rig = make_rig()
    rig.up()
    rig.start_episode()
    m = rig.diag.mark()
    assert rig.wait_state("WALKING", since=m)["state"] == "WALKING"
    rig.wait_sim_time(SETTLE_S + 0.1)
    codes = {}
    for key in ("controller", "sim", "planner"):
        proc = rig.procs[key]
        codes[key] = rig.kill(key, sig, timeout=STOP_TIMEOUT)
        if codes[key] is None:
            pytest.fail(f"{key} still running {STOP_TIMEOUT} s after {signal.Signals(sig).name}:\n{proc.tail(20)}")
    assert codes == {"controller": 0, "sim": 0, "planner": 0}, codes


# ---- e. a fall ----------------------------------------------------------------------------------------
PUSH_T = SETTLE_S + 0.3  # [s] sim time of the push (0.3 s into the walk)
PUSH_F = 600.0  # [N] forward, for push_duration 0.1 s: 60 N s


def test_a_hard_push_is_a_detected_fall_and_walk_py_says_so(walk_proc: Callable[..., subprocess.Popen[str]], probe: Any,
                                                            domain_id: int, tmp_path: Path) -> None:
    """walk.py --push SETTLE_S+0.3:600,0 (60 N s forward): the controller reports FALLEN with the reason,
    holds (every command after it is the same pose at rest), and walk.py exits non-zero with
    'fell at t = ...' after the push."""
    diag = Diag(probe, qos=DEEP)
    commands = probe.collect(C.TOPIC_JOINT_COMMANDS, JointState, DEEP)
    walk = walk_proc("--push", f"{PUSH_T}:{PUSH_F:g},0", "--steps", str(N_STEPS), "--no-compare", "--no-gif",
                     "--quiet", "--no-record", "--out", str(tmp_path / "runs"), domain_id=domain_id)  # no bag, no report
    out, err = walk.communicate(timeout=UP_TIMEOUT + WALK_TIMEOUT)
    assert walk.returncode != 0, out
    last = out.strip().splitlines()[-1]
    assert last.startswith("walk FAILED: fell at t = "), f"{last}\n{err[-2000:]}"
    t_fall = float(last.split("fell at t = ", 1)[1].split()[0])
    assert t_fall >= PUSH_T - SETTLE_S, last
    summary = json.loads(((tmp_path / "runs" / "latest").resolve() / "summary.json").read_text())
    w = summary["walks"]["heel_toe"]
    reason = w["controller_diagnostics"].get("reason", "")
    assert w["final_state"] == "FALLEN" and ("tilt" in reason or "height" in reason), w
    statuses = diag.all(C.NODE_CONTROLLER)
    i = next(i for i, v in enumerate(statuses) if v["state"] == "FALLEN")
    assert all(v["state"] == "FALLEN" for v in statuses[i:]), "FALLEN is not latched"
    # the commands after the fall: the same pose at rest (the stamp of the fall is the first at-rest one)
    msgs = sorted((m for m in episode_commands(list(commands.messages)) if stamp_ns(m.header.stamp) * 1e-9 >= PUSH_T),
                  key=lambda m: stamp_ns(m.header.stamp))
    rest = [j for j, m in enumerate(msgs) if not np.any(np.asarray(m.velocity))]
    assert rest, "no command at rest after the push"
    held = msgs[rest[0]:]
    moved = [m for m in held if not (np.array_equal(m.position, held[0].position) and not np.any(np.asarray(m.velocity)))]
    assert not moved, (
        f"{len(moved)} of {len(held)} commands after the fall (t = {stamp_ns(held[0].header.stamp) * 1e-9:.3f} s) are not "
        f"the held one, first at t = {stamp_ns(moved[0].header.stamp) * 1e-9:.3f} s "
        f"(by {float(np.max(np.abs(np.subtract(moved[0].position, held[0].position)))):.3g} rad)")
