#!/usr/bin/env python3
"""A misbehaving link between the sim and the controller: drops, duplicates and delays single
lockstep messages (the impaired-link test of the lockstep protocol, :mod:`heeltoe_msgs_py.lockstep`).

It forwards ``/joint_states`` (sim) -> ``/relay/joint_states`` and ``/relay/joint_commands`` ->
``/joint_commands`` (sim); the controller runs remapped onto the ``/relay/`` names
(``walk.py --lockstep-relay SPEC`` does all of that).  The other sensor topics go direct.

SPEC: comma-separated ``ACTION:WHICH@T[:DELAY]`` -- ACTION ``drop`` | ``dup`` | ``delay``, WHICH
``obs`` (the sim's /joint_states) or ``cmd`` (the controller's /joint_commands), T the stamp
[s, sim time] of the tick, DELAY [s, wall] for ``delay``.  Each acts once, on the first message
of that stamp in the ``--episode``-th episode seen (by the episode tag in ``header.frame_id``;
default 2: the one after walk.py's reset), e.g. ``drop:obs@3.5,dup:cmd@4.0,delay:obs@4.5:0.3``.
What it did is logged, one line per action.
"""

from __future__ import annotations

import argparse
import threading
from dataclasses import dataclass
from typing import Any

RELAY_PREFIX = "/relay"


@dataclass
class Impairment:
    action: str  # drop | dup | delay
    which: str  # obs | cmd
    stamp_ns: int
    delay: float = 0.0
    done: bool = False


def parse_spec(spec: str) -> list[Impairment]:
    out = []
    for item in filter(None, (s.strip() for s in spec.split(","))):
        head, _, rest = item.partition("@")
        action, _, which = head.partition(":")
        t, _, delay = rest.partition(":")
        if action not in ("drop", "dup", "delay") or which not in ("obs", "cmd") or not t:
            raise SystemExit(f"lockstep_relay: bad impairment '{item}' (ACTION:WHICH@T[:DELAY])")
        out.append(Impairment(action, which, round(float(t) * 1e9), float(delay or 0.3)))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--impair", default="", help="SPEC (see the module docstring)")
    ap.add_argument("--episode", type=int, default=2, help="act in the n-th episode seen (1 = the first)")
    args, _ = ap.parse_known_args(argv)
    impairments = parse_spec(args.impair)

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from heeltoe_msgs_py.base_node import qos_profile
    from heeltoe_msgs_py.contract import TOPIC_JOINT_COMMANDS, TOPIC_JOINT_STATES
    from heeltoe_msgs_py.lockstep import parse_episode

    rclpy.init()
    node = Node("heeltoe_lockstep_relay")
    log = node.get_logger()
    qos = qos_profile(TOPIC_JOINT_STATES)
    to_ctrl = node.create_publisher(JointState, RELAY_PREFIX + TOPIC_JOINT_STATES.name, qos)
    to_sim = node.create_publisher(JointState, TOPIC_JOINT_COMMANDS.name, qos_profile(TOPIC_JOINT_COMMANDS))
    episodes: list[str] = []
    lock = threading.Lock()

    def forward(which: str, pub: Any, msg: JointState) -> None:
        tag = parse_episode(msg.header.frame_id)
        with lock:
            if tag is not None and tag not in episodes:
                episodes.append(tag)
            current = tag is not None and len(episodes) >= args.episode and episodes[args.episode - 1] == tag
            ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            hit = None
            if current:
                for imp in impairments:
                    if not imp.done and imp.which == which and abs(imp.stamp_ns - ns) < 500_000:
                        imp.done = True
                        hit = imp
                        break
        if hit is None:
            pub.publish(msg)
            return
        log.info(f"{hit.action} {which} t = {ns * 1e-9:.3f} s" + (f" by {hit.delay:g} s" if hit.action == "delay" else ""))
        if hit.action == "dup":
            pub.publish(msg)
            pub.publish(msg)
        elif hit.action == "delay":
            threading.Timer(hit.delay, pub.publish, args=(msg,)).start()

    node.create_subscription(JointState, TOPIC_JOINT_STATES.name, lambda m: forward("obs", to_ctrl, m), qos)
    node.create_subscription(JointState, RELAY_PREFIX + TOPIC_JOINT_COMMANDS.name,
                             lambda m: forward("cmd", to_sim, m), qos_profile(TOPIC_JOINT_COMMANDS))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, Exception):  # noqa: BLE001 - SIGINT / a context shut down under us
        pass
    finally:
        left = [f"{i.action}:{i.which}@{i.stamp_ns * 1e-9:g}" for i in impairments if not i.done]
        if left:
            print(f"lockstep_relay: not applied (no such tick seen): {', '.join(left)}", flush=True)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
