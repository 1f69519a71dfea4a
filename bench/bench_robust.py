"""Push robustness: the largest push impulse the walking robot survives, by bisection over walk.py runs.

The push is applied at mid single support of step ``k`` (= 2), at sim time

    t_push = start_delay + start_time + step_time (k - 1) + t_ss / 2,   t_ss = step_time (1 - DSR)

(start_delay = walk.py's SETTLE_S, from heeltoe_walk.constants (3.0 s now); start_time / step_time /
DSR = double_support_ratio from config/planner.yaml; table 7.1: 3.0 + 0.7 + 1.0 + 0.45 = 5.15 s,
the right foot in stance), on base_link, for the sim's ``push_duration`` T (config/sim.yaml,
0.1 s), so the impulse is J = F T [N s] and F = J / T.

Each trial is ``walk.py --steps 4 --no-compare --no-gif --no-record --push t_push:FX,FY``:
walk.py publishes the push up front stamped t_push and the sim starts it at exactly that tick,
so a lockstep run is deterministic (``test_two_lockstep_walks_are_identical``) and ONE trial per
impulse says whether the robot survives it.  Survived = walk.py exits 0 (all steps walked, no
fall).  A run that says nothing about the push -- walk.py notes a late start or a late push ("not
tick-exact"), a node died, the start was refused, a timeout, a fall before t_push -- is invalid
and repeated (at most ``RETRIES`` times).

Per direction (forward +x, backward -x, lateral +y = to the left, towards the swing foot) a
bisection over J in [0, J_MAX] N s, ``ITERATIONS`` halvings (resolution J_MAX / 2^ITERATIONS),
after the unpushed walk (which must succeed, else every figure is 0).  Runs are sequential (2-core
machine), ~10-20 s wall each, 1 + 3 x ITERATIONS runs; the whole benchmark stops bisecting once
``WALL_BUDGET`` is spent (figure ``robust.budget_exhausted``).

Figures: ``robust.push_forward_Ns``, ``robust.push_backward_Ns``, ``robust.push_lateral_Ns``
(largest survived impulse; the smallest fall found, ``robust.fall_<direction>_Ns``, is one
resolution step above it, or absent when none fell), ``robust.walk_runs`` (walk.py runs),
``robust.invalid_runs`` (of which invalid, repeated), ``robust.baseline_ok`` (1: the unpushed
walk succeeded), ``robust.wall_s`` (the benchmark's wall time).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from heeltoe_walk.constants import SETTLE_S

ROOT = Path(__file__).resolve().parents[1]
STEPS = 4
PUSH_STEP = 2  # k: pushed at mid single support of this step
J_MAX = 40.0  # [N s] upper end of the bisection
ITERATIONS = 5  # resolution 1.25 N s
DIRECTIONS = {"forward": (1.0, 0.0), "backward": (-1.0, 0.0), "lateral": (0.0, 1.0)}
WALK_TIMEOUT = 240.0  # [s] wall per walk.py run
RETRIES = 2  # an invalid run (see outcome()) is repeated at most this often
WALL_BUDGET = 25 * 60.0  # [s] wall: no new bisection step is started after this


START_DELAY = SETTLE_S  # [s] walk.py's settle time (heeltoe_walk.constants)


def _ros_params(path: Path, node: str) -> dict[str, Any]:
    import yaml

    data = yaml.safe_load(path.read_text()) or {}
    return dict((data.get(node) or {}).get("ros__parameters") or {})


def push_time(k: int = PUSH_STEP) -> float:
    """t_push [s] of the module docstring, from config/planner.yaml, on the 1 ms grid."""
    pl = _ros_params(ROOT / "config" / "planner.yaml", "heeltoe_planner")
    step_time = float(pl.get("step_time", 1.0))
    t_ss = step_time * (1.0 - float(pl.get("double_support_ratio", 0.1)))
    return round(START_DELAY + float(pl.get("start_time", 0.7)) + step_time * (k - 1) + 0.5 * t_ss, 3)


def push_duration() -> float:
    """T [s]: the sim's push_duration (config/sim.yaml)."""
    return float(_ros_params(ROOT / "config" / "sim.yaml", "heeltoe_sim").get("push_duration", 0.1))


def walk(t_push: float | None, force: tuple[float, float], out: Path, domain_id: int) -> tuple[bool, str, float, bool]:
    """One walk.py run in ROS domain ``domain_id``, pushed with ``force`` [N] at ``t_push`` (none if
    None): (exit 0, last line, wall s, tick-exact: walk.py noted neither a late start nor a late push)."""
    # not --quiet: walk.py notes only then that a start or a push came late ("not tick-exact")
    args = ["--steps", str(STEPS), "--no-compare", "--no-gif", "--no-record", "--out", str(out)]
    if t_push is not None:
        args += ["--push", f"{t_push!r}:{force[0]!r},{force[1]!r}"]
    env = dict(os.environ)
    env["HEELTOE_DOMAIN_ID"] = str(domain_id)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    t0 = time.monotonic()
    try:
        proc = subprocess.run([sys.executable, str(ROOT / "walk.py"), *args], capture_output=True, text=True,
                              timeout=WALK_TIMEOUT, cwd=ROOT, env=env)
    except subprocess.TimeoutExpired:
        return False, f"walk.py did not finish within {WALK_TIMEOUT:.0f} s", time.monotonic() - t0, True
    lines = proc.stdout.strip().splitlines()
    last = lines[-1] if lines else proc.stderr.strip()[-200:]
    return proc.returncode == 0, last, time.monotonic() - t0, "not tick-exact" not in proc.stdout


def outcome(ok: bool, line: str, t_push: float | None, exact: bool = True) -> str:
    """'survived', 'fell' (at or after the push), or 'invalid': the run says nothing about the push
    (a late start or push, the start refused, a timeout, a node died, or a fall before the push;
    walk.py's fall time is when it noticed the fall, so a time before the push means before it)."""
    if not exact:
        return "invalid"
    marker = "fell at t = "
    if marker in line:
        t_walk = float(line.split(marker, 1)[1].split()[0])  # [s] into the walk
        if t_push is None:
            return "fell"
        return "fell" if START_DELAY + t_walk >= t_push - 1e-9 else "invalid"
    return "survived" if ok else "invalid"


def walk_valid(t_push: float | None, force: tuple[float, float], out: Path, domain_id: int,
               stats: dict[str, Any]) -> tuple[str, str, float]:
    """:func:`walk` until its outcome is not 'invalid' (at most 1 + RETRIES runs; then 'invalid')."""
    result, line, wall = "invalid", "", 0.0
    for _ in range(1 + RETRIES):
        ok, line, wall, exact = walk(t_push, force, out, domain_id)
        stats["runs"] += 1
        result = outcome(ok, line, t_push, exact)
        if result != "invalid":
            break
        stats["invalid"] += 1
        print(f"[robust]   invalid run, once more: {line}{'' if exact else ' (not tick-exact)'}", flush=True)
    return result, line, wall


def run() -> dict[str, float]:
    from heeltoe_msgs_py.environment import reserve_domain_id

    t_start = time.monotonic()
    t_push, T = push_time(), push_duration()
    domain_id = reserve_domain_id()  # held by this process; walk.py uses it
    stats: dict[str, Any] = {"runs": 0, "invalid": 0}
    out: dict[str, float] = {}
    exhausted = False
    with tempfile.TemporaryDirectory(prefix="bench_robust_") as tmp:
        base, line, wall = walk_valid(None, (0.0, 0.0), Path(tmp), domain_id, stats)
        ok = base == "survived"
        print(f"[robust] unpushed {STEPS}-step walk: {base} ({wall:.0f} s) {line}", flush=True)
        out["robust.baseline_ok"] = 1.0 if ok else 0.0
        for name, (ux, uy) in DIRECTIONS.items():
            lo, hi = 0.0, J_MAX  # lo: survived (the unpushed walk), hi: the smallest fall (J_MAX: untested)
            fell = False
            if ok:
                for _ in range(ITERATIONS):
                    if time.monotonic() - t_start > WALL_BUDGET:
                        exhausted = True
                        break
                    J = 0.5 * (lo + hi)
                    F = J / T
                    result, line, wall = walk_valid(t_push, (F * ux, F * uy), Path(tmp), domain_id, stats)
                    print(f"[robust] {name:8s} J = {J:6.3f} N s (F = {F:6.1f} N at t = {t_push:.3f} s): "
                          f"{result} ({wall:.0f} s) {line}", flush=True)
                    if result == "survived":
                        lo = J
                    else:  # a fall (or, after the retries, still no valid run: counted as not survived)
                        hi, fell = J, True
                print(f"[robust] {name}: survives {lo:.2f} N s; "
                      + (f"falls at {hi:.2f} N s" if fell else f"no fall up to {lo:.2f} N s"), flush=True)
            else:
                print(f"[robust] {name}: not measured (the unpushed walk fails)", flush=True)
            out[f"robust.push_{name}_Ns"] = round(lo, 3)
            if fell:
                out[f"robust.fall_{name}_Ns"] = round(hi, 3)
    out["robust.walk_runs"] = float(stats["runs"])
    out["robust.invalid_runs"] = float(stats["invalid"])
    out["robust.budget_exhausted"] = 1.0 if exhausted else 0.0
    out["robust.wall_s"] = round(time.monotonic() - t_start, 1)
    return out


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key} = {value}")
