#!/usr/bin/env python3
"""Compare two `walk.py` runs bit for bit: `/joint_states` and `/heeltoe_sim/odom` over the walk,
and every physical metric of `summary.json` (the wall-clock ones may differ).

    .venv/bin/python tools/compare_runs.py runs/A runs/B      # exit 0 iff identical

Used to show that a refactoring or an optimisation leaves the lockstep walk unchanged: run the
same walk on the old and the new code, then compare.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

# summary.json metrics that depend on the wall clock or the machine, not on the physics
WALL_CLOCK_METRICS = ("timing", "real_time_factor", "message_counts")
TOPICS: dict[str, Callable[[Any], tuple[float, ...]]] = {
    "/joint_states": lambda m: tuple(m.position) + tuple(m.velocity),
    "/heeltoe_sim/odom": lambda m: (m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z,
                                    m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                                    m.pose.pose.orientation.z, m.pose.pose.orientation.w),
}


def _summary(run: Path) -> dict[str, Any]:
    return json.loads((run / "summary.json").read_text())


def _samples(run: Path, t0_ns: int, t1_ns: int) -> dict[str, dict[int, tuple[float, ...]]]:
    """The last sample per stamp (the last episode wins) inside [t0, t1], per compared topic."""
    from heeltoe_walk.bag import read_bag_any

    bag = read_bag_any(run / "walk.mcap", topics=list(TOPICS))
    out: dict[str, dict[int, tuple[float, ...]]] = {}
    for topic, field in TOPICS.items():
        by_t: dict[int, tuple[float, ...]] = {}
        for _, m in bag.get(topic, []):
            t = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            by_t[t] = field(m)
        out[topic] = {t: v for t, v in by_t.items() if t0_ns <= t <= t1_ns}
    return out


def compare(run_a: Path, run_b: Path) -> list[str]:
    """Every difference between the two runs, as readable lines (empty = bit-identical)."""
    sa, sb = _summary(run_a), _summary(run_b)
    diffs: list[str] = []
    if sa.get("ok") != sb.get("ok"):
        diffs.append(f"ok: {sa.get('ok')} vs {sb.get('ok')} ({sa.get('reason')!r} / {sb.get('reason')!r})")
    ma = {k: v for k, v in sa["metrics"].items() if k not in WALL_CLOCK_METRICS}
    mb = {k: v for k, v in sb["metrics"].items() if k not in WALL_CLOCK_METRICS}
    for k in sorted(set(ma) ^ set(mb)):
        diffs.append(f"metric {k} only in {'A' if k in ma else 'B'}")
    for k in sorted(set(ma) & set(mb)):
        if json.dumps(ma[k], sort_keys=True) != json.dumps(mb[k], sort_keys=True):
            diffs.append(f"metric {k}: {str(ma[k])[:80]} vs {str(mb[k])[:80]}")
    start = ma.get("walk_start_sim_s", 0.0)
    t0 = round(start * 1e9)
    t1 = round((start + max(ma.get("evaluated_until_s", 0.0), mb.get("evaluated_until_s", 0.0))) * 1e9)
    a, b = _samples(run_a, t0, t1), _samples(run_b, t0, t1)
    for topic in TOPICS:
        ta, tb = a[topic], b[topic]
        if set(ta) != set(tb):
            diffs.append(f"{topic}: {len(ta)} vs {len(tb)} samples, {len(set(ta) ^ set(tb))} stamps in one only")
        differ = [t for t in sorted(set(ta) & set(tb)) if ta[t] != tb[t]]
        if differ:
            worst = max(max(abs(x - y) for x, y in zip(ta[t], tb[t], strict=True)) for t in differ)
            diffs.append(f"{topic}: {len(differ)} of {len(ta)} samples differ, first at t = {differ[0] * 1e-9:.3f} s, "
                         f"largest difference {worst:.3g}")
    return diffs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_a", type=Path)
    ap.add_argument("run_b", type=Path)
    args = ap.parse_args(argv)
    diffs = compare(args.run_a.resolve(), args.run_b.resolve())
    for line in diffs:
        print(line)
    print("identical" if not diffs else f"{len(diffs)} difference(s)")
    return 0 if not diffs else 1


if __name__ == "__main__":
    sys.exit(main())
