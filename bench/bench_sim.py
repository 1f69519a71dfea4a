"""Benchmarks of the simulator: the PyBullet backend alone, lockstep in one process, and
lockstep through DDS (sim_node process <-> a hold-pose controller process).

``run()`` returns:

* ``sim.physics_steps_per_s``: backend alone (stand pose held), physics steps per wall second
  (``step(None)``: physics + the per-step F/T sums), best of 3 interleaved runs;
  ``sim.physics_steps_per_s_reference_path`` the same with ``StepOptions(fast_step=False)`` (the code path
  it replaced, bit-identical results) and ``sim.stepsimulation_per_s`` PyBullet's bare
  ``stepSimulation`` (physics alone: the ceiling), side by side;
* ``sim.lockstep_ticks_per_s_inprocess``: backend + a hold-pose controller in one process, no
  DDS (control ticks per wall second);
* ``sim.lockstep_ticks_per_s_ros``: ``sim_node`` in lockstep <-> a hold-pose controller node in
  another process (this file run with ``--hold-controller``), through DDS;
* ``sim.ros_overhead_ratio`` = inprocess / ros (how much the ROS round trip costs).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
ROS_WINDOW_S = 3.0  # [s] wall, lockstep ticks counted over this window


def _physics_rates(n_ticks: int = 400, repeats: int = 3) -> dict[str, float]:
    """Physics steps per wall second, standing (stand pose held), side by side and interleaved
    (best of ``repeats``; the machine is shared): ``step(None)`` with the fast path
    (``StepOptions.fast_step``, the product), with the reference path it replaced, and PyBullet's bare
    ``stepSimulation`` (the ceiling: physics alone, no sensors)."""
    import pybullet as p

    import heeltoe_sim.backend as backend
    from heeltoe_model.robot import load_robot

    best = {"fast": 0.0, "reference": 0.0, "bare": 0.0}
    with backend.PyBulletBackend(load_robot()) as sim:
        for _ in range(repeats):
            for mode in best:
                sim.reset()
                sim.step_options = backend.StepOptions(fast_step=mode == "fast")
                t0 = time.perf_counter()
                if mode == "bare":
                    for _ in range(n_ticks * sim.substeps):
                        p.stepSimulation(physicsClientId=sim.client_id)
                else:
                    for _ in range(n_ticks):
                        sim.step(None)
                best[mode] = max(best[mode], n_ticks * sim.substeps / (time.perf_counter() - t0))
    return {
        "sim.physics_steps_per_s": best["fast"],
        "sim.physics_steps_per_s_reference_path": best["reference"],
        "sim.stepsimulation_per_s": best["bare"],
    }


def _backend_rates(n_ticks: int = 600) -> tuple[float, float]:
    from heeltoe_model.robot import load_robot
    from heeltoe_msgs_py.types import JointCommand
    from heeltoe_sim.backend import PyBulletBackend

    robot = load_robot()
    with PyBulletBackend(robot) as sim:
        sim.reset()
        t0 = time.perf_counter()
        for _ in range(n_ticks):
            sim.step(None)
        steps_per_s = n_ticks * sim.substeps / (time.perf_counter() - t0)

        hold = sim.stand_command().position
        zero = np.zeros_like(hold)
        obs = sim.reset()
        t0 = time.perf_counter()
        for _ in range(n_ticks):
            # a hold-pose "controller": reads the observation, returns the stand pose
            cmd = JointCommand(hold + 0.0 * obs.q, zero)
            obs = sim.step(cmd)
        ticks_per_s = n_ticks / (time.perf_counter() - t0)
    return steps_per_s, ticks_per_s


def _ros_rate() -> float:
    from heeltoe_msgs_py.environment import localhost_env, reserve_domain_id
    from heeltoe_walk.processes import NodeProcess

    env = localhost_env(domain_id=reserve_domain_id())
    exe = Path(sys.executable).parent / "sim_node"
    if not exe.exists():
        exe = Path(sys.executable).parent.parent / "lib" / "heeltoe_sim" / "sim_node"
    with tempfile.TemporaryDirectory() as tmp:
        sim = NodeProcess("bench_sim", [str(exe), "--ros-args", "-p", "lockstep:=true"], env, Path(tmp)).start()
        try:
            out = subprocess.run(
                [sys.executable, str(HERE), "--hold-controller", "--window", str(ROS_WINDOW_S)],
                env=env, capture_output=True, text=True, timeout=60.0,
            )
        finally:
            sim.stop(timeout=2.0)
        if out.returncode != 0:
            raise RuntimeError(f"hold controller failed: {out.stderr[-2000:]}")
        return float(json.loads(out.stdout.strip().splitlines()[-1])["ticks_per_s"])


def _hold_controller(window: float) -> int:
    """A hold-pose controller node: answers every /joint_states with the stand pose stamped like
    it; prints the lockstep tick rate over ``window`` s once the sim reports it in lockstep."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from heeltoe_model.robot import load_robot, stand_pose
    from heeltoe_msgs_py import diagnostics as dg
    from heeltoe_msgs_py.base_node import qos_profile
    from heeltoe_msgs_py.contract import TOPIC_DIAGNOSTICS, TOPIC_JOINT_COMMANDS, TOPIC_JOINT_STATES
    from heeltoe_msgs_py.conversions import arrays_to_joint_state

    rclpy.init()
    node = Node("bench_hold_controller")
    q = stand_pose(load_robot(), 0.55)
    template = arrays_to_joint_state(0.0, q, np.zeros(12))
    pub = node.create_publisher(JointState, TOPIC_JOINT_COMMANDS.name, qos_profile(TOPIC_JOINT_COMMANDS))
    state = {"lockstep": False, "t0": 0.0, "n": 0, "done": False}

    def on_state(msg: JointState) -> None:
        template.header.stamp = msg.header.stamp
        pub.publish(template)
        if state["lockstep"] and not state["done"]:
            now = time.perf_counter()
            if state["t0"] == 0.0:
                state["t0"] = now
            elif now - state["t0"] < window:
                state["n"] += 1
            else:
                state["done"] = True

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if any(kv.key == dg.CONTROLLER and kv.value == dg.CONTROLLER_PRESENT for kv in st.values):
                state["lockstep"] = True

    node.create_subscription(JointState, TOPIC_JOINT_STATES.name, on_state, qos_profile(TOPIC_JOINT_STATES))
    node.create_subscription(DiagnosticArray, TOPIC_DIAGNOSTICS.name, on_diag, qos_profile(TOPIC_DIAGNOSTICS))
    ex = EventsExecutor()
    ex.add_node(node)
    deadline = time.monotonic() + 30.0 + window
    while not state["done"] and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.1)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps({"ticks_per_s": state["n"] / window if state["done"] else 0.0}))
    return 0 if state["done"] else 1


def run() -> dict[str, float]:
    out = _physics_rates()
    _, inproc = _backend_rates()
    ros = _ros_rate()
    out.update({
        "sim.lockstep_ticks_per_s_inprocess": inproc,
        "sim.lockstep_ticks_per_s_ros": ros,
        "sim.ros_overhead_ratio": inproc / ros if ros > 0 else float("inf"),
    })
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--hold-controller", action="store_true", help="run the hold-pose controller node")
    ap.add_argument("--window", type=float, default=ROS_WINDOW_S)
    args = ap.parse_args()
    if args.hold_controller:
        return _hold_controller(args.window)
    for k, v in run().items():
        print(f"{k:40s} {v:12.1f}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
