#!/usr/bin/env python3
"""In-process push recovery by stepping (issue #15): the command line of
:func:`heeltoe_walk.recovery_episode.recovery_walk` (the in-process walk plus the nodes' step
adjustment path, no ROS) -- for experiments on why a push is (not) recovered.

    .venv/bin/python tools/push_recovery_loop.py --push 5.15:250,0 [--off] [--steps 4]

Prints one JSON line: the fall time (or None), the final error, every request and update.
``step_adjustment`` off (``--off``) also turns ``swing_fade_max_rate`` off, as the controller
node does.
"""

from __future__ import annotations

import argparse
import json
import sys

from heeltoe_walk.arguments import parse_push
from heeltoe_walk.recovery_episode import DELAY, recovery_walk


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--push", default="", help="TIME:FX,FY (sim time, N, base_link axes = odom on a straight walk)")
    ap.add_argument("--off", action="store_true", help="step_adjustment false")
    ap.add_argument("--delay", type=float, default=DELAY)
    ns = ap.parse_args(argv[1:])
    push = parse_push(ns.push) if ns.push else None
    res = recovery_walk(push, ns.steps, not ns.off, ns.delay, verbose=True)
    print(json.dumps(res.figures))
    return 0 if res.episode.fell_at is None else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
