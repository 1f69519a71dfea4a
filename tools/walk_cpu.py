#!/usr/bin/env python3
"""Where a lockstep walk's CPU goes, per process and thread: CPU milliseconds per control tick.

    .venv/bin/python tools/walk_cpu.py -- --no-compare --no-report --quiet --steps 4 --out /tmp/runs

runs ``walk.py`` with the arguments after ``--`` (HEELTOE_DOMAIN_ID from the environment, 0
unless set), samples every 0.5 s the CPU time (utime + stime, /proc) of every thread of the
processes of that domain, and prints, over the window in which the sim process is busy, each
process's CPU per tick (the ticks: the bag's ``/clock`` messages received in the window) and its
busiest threads.  CPU time, unlike wall time, hardly depends on what else the machine runs, so
two versions of the code can be compared on a shared machine; the window's real-time factor is
printed too (that one depends on the load).  Linux only.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TCK = os.sysconf("SC_CLK_TCK")
Sample = tuple[float, dict[str, tuple[str, dict[str, float]]]]  # (wall time, {pid: (name, {thread: cpu s})})


def sample(domain: str) -> dict[str, tuple[str, dict[str, float]]]:
    """{pid: (program name, {"tid:comm": CPU seconds})} of the processes with HEELTOE_DOMAIN_ID=domain."""
    out: dict[str, tuple[str, dict[str, float]]] = {}
    me = str(os.getpid())
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            env = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
            if pid == me or f"HEELTOE_DOMAIN_ID={domain}".encode() not in env:
                continue
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            name = next((Path(a.decode()).name for a in argv[1:] if a and not a.startswith(b"-")), "?")
            threads = {}
            for tid in os.listdir(f"/proc/{pid}/task"):
                stat = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
                fields = stat[stat.rindex(")") + 2:].split()
                threads[f"{tid}:{stat[stat.index('(') + 1:stat.rindex(')')]}"] = (int(fields[11]) + int(fields[12])) / TCK
        except OSError:
            continue  # gone meanwhile
        out[pid] = (name, threads)
    return out


def busy_window(samples: list[Sample]) -> tuple[int, int]:
    """The longest run of samples in which the sim process used > 8 % of a core."""
    def sim_cpu(s: Sample) -> float | None:
        return next((sum(th.values()) for name, th in s[1].values() if name == "sim_node"), None)

    best, cur = (0, 0), None
    for i in range(1, len(samples)):
        a, b = sim_cpu(samples[i - 1]), sim_cpu(samples[i])
        busy = a is not None and b is not None and (b - a) / (samples[i][0] - samples[i - 1][0]) > 0.08
        if busy:
            cur = (cur[0] if cur else i - 1, i)
            if cur[1] - cur[0] > best[1] - best[0]:
                best = cur
        else:
            cur = None
    return best


def report(samples: list[Sample], bag: Path) -> None:
    sys.path.insert(0, str(ROOT / "src" / "heeltoe_walk"))
    from heeltoe_walk.bag import iter_raw

    a, b = busy_window(samples)
    (ta, sa), (tb, sb) = samples[a], samples[b]
    ticks = sum(1 for _t, _s, log_ns, _p, _d in iter_raw(bag, ["/clock"]) if ta <= log_ns * 1e-9 <= tb)
    if ticks == 0:
        raise SystemExit("no /clock message in the busy window")
    print(f"window {tb - ta:.1f} s wall, {ticks} ticks, real-time factor {ticks * 0.005 / (tb - ta):.3f}")
    total = 0.0
    for pid, (name, threads) in sorted(sb.items(), key=lambda kv: kv[1][0]):
        if pid not in sa:
            continue
        d = {k: v - sa[pid][1].get(k, 0.0) for k, v in threads.items()}
        total += sum(d.values())
        top = sorted(d.items(), key=lambda kv: -kv[1])[:5]
        parts = "  ".join(f"{re.sub(r'^.*:', '', k)}[{k.split(':')[0]}] {v * 1e3 / ticks:.2f}" for k, v in top if v > 0)
        print(f"{name:16s} {sum(d.values()) * 1e3 / ticks:6.2f} ms/tick   {parts}")
    print(f"{'total':16s} {total * 1e3 / ticks:6.2f} ms CPU per tick ({total / (tb - ta):.2f} cores)")


def main(argv: list[str]) -> int:
    walk_args = argv[argv.index("--") + 1:] if "--" in argv else argv
    domain = os.environ.get("HEELTOE_DOMAIN_ID", "0")
    samples: list[Sample] = []
    done = threading.Event()

    def sampler() -> None:
        while not done.is_set():
            samples.append((time.time(), sample(domain)))
            done.wait(0.5)

    th = threading.Thread(target=sampler, daemon=True)
    th.start()
    started = time.time()
    code = subprocess.call([sys.executable, str(ROOT / "walk.py"), *walk_args], cwd=ROOT)
    done.set()
    th.join()
    out = Path(walk_args[walk_args.index("--out") + 1]) if "--out" in walk_args else ROOT / "runs"
    bags = [p for p in out.glob("*/walk.mcap") if p.stat().st_mtime >= started]
    if code != 0 or not bags:
        print(f"walk.py exited {code}; bag: {bags or 'none'}")
        return code or 1
    report([s for s in samples if s[1]], max(bags, key=lambda p: p.stat().st_mtime))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
