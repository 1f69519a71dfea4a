"""The push map (issue #15, ``make bench BENCH_ARGS=push_map``; ``BENCH_ARGS="push_map --quick"``):
the largest push the robot survives per direction x gait instant while walking, and per direction
while standing, by bisection over ``walk.py`` runs, for each configuration side by side.

The cells, push times, bisection, outcome of a run, keys and aggregation are
:mod:`heeltoe_walk.push_map` (ROS-free, unit-tested); this module runs the walks:

* a walking trial is ``walk.py --steps 4 --no-compare --no-gif --no-record --push t:FX,FY`` plus
  the configuration's ``--param`` overrides, t from the plan's timing (step 2: 25/50/75 % of SS_2,
  the middle of DS_2; table 7.1 + start_delay 3.0 s: 4.925 / 5.15 / 5.375 / 5.65 s);
* a standing trial is the 2-step walk with ``controller.start_delay:=6.0``, pushed at t = 3.0 s
  (IDLE, at rest): a fall before 6.0 s is a fall (after it: reported, ``stand_walk_falls``);
* per configuration, the unpushed 4-step walk and the unpushed standing trial first: if one fails,
  its cells are not measured (0);
* 0.1 s pushes (the sim's push_duration) on base_link, survived impulse to 1.25 N s (brackets
  40 N s walking, 80 N s standing; doubled when survived, up to 4x);
* each search starts from the cell's stored result (bench/results.json; --quick and the full map
  share cells) when there is one -- 2 walks when it has not moved -- else bisects [0, bracket]
  (``--fresh``: always the latter);
* a wall budget (``HEELTOE_PUSH_MAP_BUDGET_MIN``, 150 min): no trial starts after it;
* ``JOBS`` (2, ``HEELTOE_PUSH_MAP_JOBS``) trials in parallel, each worker with a ROS domain id of its own
  (``HEELTOE_PUSH_MAP_DOMAINS=110,111``: these ids, else reserved ones); a walk.py run that
  says nothing about its push (late start or push, a node died, timeout, fall before the push) is
  repeated at most ``RETRIES`` times, then counted as a fall.

Configurations (:func:`configurations`): ``default`` (the yamls as shipped, keys ``push.*``), and,
once the controller declares ``step_adjustment`` (issue #15), the other setting of it
(``push.step_adjustment_off.*`` or ``push.step_adjustment_on.*``) in the same run; add more to
``EXTRA_CONFIGURATIONS``.

Keys: :mod:`heeltoe_walk.push_map` (``push.walk_min_Ns``, ``push.walk_median_Ns``,
``push.stand_min_Ns``, ``_mps`` twins, one per cell), plus ``push.walk_runs``,
``push.invalid_runs``, ``push.unbounded_cells``, ``push.stand_walk_falls``,
``push.budget_exhausted``, ``push.wall_s`` (``push.quick.*`` for --quick).  The table goes to
``docs/push_map.md`` and the polar plot to ``docs/push_map.svg`` (``push_map_quick.*``).
``HEELTOE_PUSH_MAP=quick`` is the same as ``--quick``.  ``--stand``: the 8 standing cells alone
(their keys as in the map; the run's bookkeeping under ``push.stand_only.*``; docs/push_map_stand.*).
"""

from __future__ import annotations

import os
import queue
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
JOBS = int(os.environ.get("HEELTOE_PUSH_MAP_JOBS", "2"))
WALK_TIMEOUT = 240.0  # [s] wall per walk.py run
RETRIES = 2
# [s] wall: no new trial is started after this (push.budget_exhausted says so); a fresh two-configuration
# map takes ~1 h on an idle 2-core machine, ~2 h on a shared one (docs/results.md)
WALL_BUDGET = 60.0 * float(os.environ.get("HEELTOE_PUSH_MAP_BUDGET_MIN", "150"))
EXTRA_CONFIGURATIONS: list[tuple[str, dict[str, dict[str, Any]]]] = []

_print_lock = threading.Lock()


def log(msg: str) -> None:
    with _print_lock:
        print(f"[push_map] {msg}", flush=True)


def _walk_module() -> Any:
    """walk.py's orchestration: its yaml loader, SETTLE_S and the nodes' declared parameter names."""
    from types import SimpleNamespace

    from heeltoe_walk import constants, parameters

    return SimpleNamespace(SETTLE_S=constants.SETTLE_S, NODES=constants.NODES, load_yaml_params=parameters.load_yaml_params,
                           declared_parameter_names=parameters.declared_parameter_names)


def configurations() -> list[tuple[str, dict[str, dict[str, Any]]]]:
    """[(name, {node: {param: value}})]: 'default' first (its keys are unprefixed), then the other
    ``step_adjustment`` setting when the controller declares it, then EXTRA_CONFIGURATIONS."""
    walk = _walk_module()
    configs: list[tuple[str, dict[str, dict[str, Any]]]] = [("default", {})]
    if "step_adjustment" in walk.declared_parameter_names()["controller"]:
        _, node_name, yaml_path = walk.NODES["controller"]
        yaml_ctrl = walk.load_yaml_params(yaml_path, node_name)
        if "step_adjustment" in yaml_ctrl:
            on = bool(yaml_ctrl["step_adjustment"])
        else:
            from heeltoe_controller import controller_config as ctrl_core

            on = bool(getattr(ctrl_core.ControllerConfig(), "step_adjustment", True))
        configs.append((f"step_adjustment_{'off' if on else 'on'}", {"controller": {"step_adjustment": not on}}))
    return configs + list(EXTRA_CONFIGURATIONS)


def _param_args(overrides: dict[str, dict[str, Any]]) -> list[str]:
    out: list[str] = []
    for node, values in overrides.items():
        for name, value in values.items():
            text = ("true" if value else "false") if isinstance(value, bool) else repr(value)
            out += ["--param", f"{node}.{name}:={text}"]
    return out


class Runner:
    """Runs walk.py trials, each in a worker's own ROS domain (a queue of reserved domain ids)."""

    def __init__(self, tmp: Path, jobs: int, t_start: float):
        from heeltoe_msgs_py.environment import reserve_domain_id

        self.domains: queue.Queue[int] = queue.Queue()
        held: list[int] = []
        seed = os.getpid()
        fixed = [int(v) for v in os.environ.get("HEELTOE_PUSH_MAP_DOMAINS", "").split(",") if v.strip()]
        held.extend(fixed[:jobs])  # given domain ids (an engineer's own range), else reserved ones
        while len(held) < jobs:  # reserve_domain_id returns a domain this process holds for its seed's first pick
            d = reserve_domain_id(seed=seed)
            seed += 1
            if d not in held:
                held.append(d)
        for d in held:
            self.domains.put(d)
        self.tmp = tmp
        self.t_start = t_start
        self.stats = {"runs": 0, "invalid": 0, "stand_walk_falls": 0, "exhausted": 0}
        self._lock = threading.Lock()

    def over_budget(self) -> bool:
        return time.monotonic() - self.t_start > WALL_BUDGET

    def walk(self, steps: int, overrides: dict[str, dict[str, Any]], push: tuple[float, float, float] | None,
             domain: int) -> tuple[bool, str, float, bool]:
        """(exit 0, last line, wall s, tick-exact) of one walk.py run."""
        args = ["--steps", str(steps), "--no-compare", "--no-gif", "--no-record",
                "--out", str(self.tmp / f"domain{domain}"), *_param_args(overrides)]
        if push is not None:
            args += ["--push", f"{push[0]!r}:{push[1]!r},{push[2]!r}"]
        env = dict(os.environ)
        env["HEELTOE_DOMAIN_ID"] = str(domain)
        env["ROS_DOMAIN_ID"] = str(domain)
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

    def trial(self, steps: int, overrides: dict[str, dict[str, Any]], push: tuple[float, float, float] | None,
              start_delay: float, watch_until: float | None, label: str) -> str:
        """'survived' / 'fell' / 'invalid' (after the retries) of one trial."""
        from heeltoe_walk.push_map import INVALID, classify

        domain = self.domains.get()
        try:
            result = INVALID
            for _ in range(1 + RETRIES):
                ok, line, wall, exact = self.walk(steps, overrides, push, domain)
                oc = classify(ok, line, None if push is None else push[0], start_delay, exact, watch_until)
                with self._lock:
                    self.stats["runs"] += 1
                    self.stats["invalid"] += oc.result == INVALID
                    self.stats["stand_walk_falls"] += oc.fell_after_watch
                result = oc.result
                log(f"{label}: {result}{' (fell in the walk after the standing window)' if oc.fell_after_watch else ''}"
                    f" ({wall:.0f} s, domain {domain}) {line}")
                if result != INVALID:
                    break
            return result
        finally:
            self.domains.put(domain)


def stored_guesses(quick: bool) -> dict[str, float]:
    """Earlier results (bench/results.json) as {key: J}: the starting guesses of the searches."""
    import json

    path = ROOT / "bench" / "results.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    return {k: float(v) for k, v in data.items() if k.startswith("push.") and k.endswith("_Ns")
            and isinstance(v, (int, float))}


def guess_for(stored: dict[str, float], prefix: str, cell: Any, quick: bool) -> float | None:
    """The stored result of ``cell`` under ``prefix``; for --quick also the full map's (and back)."""
    from heeltoe_walk import push_map as pm

    keys = [pm.cell_key(prefix, cell)]
    alt = prefix.replace("push.quick", "push", 1) if quick else prefix.replace("push", "push.quick", 1)
    keys.append(pm.cell_key(alt, cell))
    for k in keys:
        if k in stored:
            return stored[k]
    return None


def run(quick: bool | None = None, fresh: bool = False, stand: bool = False) -> dict[str, float]:
    """The map (``quick``: 4 directions x mid SS; ``stand``: the 8 standing cells alone;
    ``fresh``: no stored guesses)."""
    import yaml

    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.gait import plan_gait
    from heeltoe_walk import push_map as pm

    if quick is None:
        quick = os.environ.get("HEELTOE_PUSH_MAP", "") == "quick"
    t_start = time.monotonic()
    walk = _walk_module()
    robot = load_robot()
    mass = float(robot.total_mass)
    sim_yaml = yaml.safe_load((ROOT / "config" / "sim.yaml").read_text())
    T = float(sim_yaml["heeltoe_sim"]["ros__parameters"].get("push_duration", 0.1))
    configs = configurations()
    the_cells = pm.cells(quick=quick, only=pm.STAND if stand else None)
    log(f"{len(the_cells)} cells x {len(configs)} configurations ({', '.join(n for n, _ in configs)}), "
        f"{JOBS} walks in parallel, push {T:g} s, total mass {mass:g} kg")

    def walk_start_delay(overrides: dict[str, dict[str, Any]]) -> float:
        """The walk's start [s sim time]: walk.py's SETTLE_S unless the configuration sets start_delay."""
        return float(overrides.get("controller", {}).get("start_delay", walk.SETTLE_S))

    def walk_params(overrides: dict[str, dict[str, Any]]) -> WalkParams:
        pl = walk.load_yaml_params(walk.NODES["planner"][2], walk.NODES["planner"][1])
        pl.update(overrides.get("planner", {}))
        pl["n_steps"] = pm.WALK_STEPS
        return WalkParams(**{k: v for k, v in pl.items() if k in WalkParams.__dataclass_fields__})

    stored = {} if fresh else stored_guesses(quick)
    prefixes = {name: pm.config_prefix(name, primary=(i == 0), quick=quick) for i, (name, _) in enumerate(configs)}
    results: dict[str, dict[pm.Cell, float]] = {}
    unbounded: dict[str, dict[pm.Cell, bool]] = {}
    with tempfile.TemporaryDirectory(prefix="bench_push_map_") as tmp:
        runner = Runner(Path(tmp), JOBS, t_start)
        pool = ThreadPoolExecutor(max_workers=JOBS)
        # the unpushed trials of every configuration first
        base_jobs = {}
        for name, ov in configs:
            if any(c.mode == pm.WALK for c in the_cells):
                base_jobs[(name, pm.WALK)] = pool.submit(runner.trial, pm.WALK_STEPS, ov, None, walk_start_delay(ov),
                                                         None, f"{name} unpushed walk")
            if any(c.mode == pm.STAND for c in the_cells):
                ov_s = _stand_overrides(ov, pm)
                base_jobs[(name, pm.STAND)] = pool.submit(runner.trial, pm.STAND_STEPS, ov_s, None, pm.stand_start_delay(),
                                                          pm.stand_start_delay(), f"{name} unpushed stand")
        base_ok = {k: f.result() == pm.SURVIVED for k, f in base_jobs.items()}

        def measure(name: str, ov: dict[str, dict[str, Any]], cell: pm.Cell) -> tuple[float, bool]:
            if not base_ok.get((name, cell.mode), False):
                log(f"{name} {cell.name}: not measured (the unpushed {cell.mode} trial failed)")
                return 0.0, False
            if cell.mode == pm.WALK:
                assert cell.instant is not None
                sd = walk_start_delay(ov)
                t_push = pm.push_time(plan_gait(walk_params(ov), robot), cell.instant, sd)
                steps, ov_c, watch, bracket = pm.WALK_STEPS, ov, None, pm.WALK_BRACKET
            else:
                sd, t_push = pm.stand_start_delay(), pm.STAND_PUSH_TIME
                steps, ov_c, watch, bracket = pm.STAND_STEPS, _stand_overrides(ov, pm), sd, pm.STAND_BRACKET
            guess = guess_for(stored, prefixes[name], cell, quick)
            bis = pm.Bisection(hi=bracket, guess=guess)
            if guess is not None:
                log(f"{name} {cell.name}: starts from the stored {guess:.2f} N s")
            while (J := bis.next()) is not None:
                if runner.over_budget():
                    runner.stats["exhausted"] += 1
                    log(f"{name} {cell.name}: wall budget spent, stops at {bis.lo:.2f} N s")
                    break
                fx, fy = pm.push_force(J, cell.direction_deg, T)
                res = runner.trial(steps, ov_c, (t_push, fx, fy), sd, watch,
                                   f"{name} {cell.name} J = {J:6.3f} N s (F = {fx:+7.1f},{fy:+7.1f} N at t = {t_push:.3f} s)")
                bis.record(J, res == pm.SURVIVED)
            log(f"{name} {cell.name}: survives {bis.lo:.2f} N s ({bis.lo / mass:.3f} m/s)"
                + (f", falls at {bis.fell:.2f} N s" if bis.fell is not None else ", no fall found"))
            return bis.lo, bis.unbounded

        futures = {(name, cell): pool.submit(measure, name, ov, cell) for name, ov in configs for cell in the_cells}
        for (name, cell), fut in futures.items():
            j, unb = fut.result()
            results.setdefault(name, {})[cell] = j
            unbounded.setdefault(name, {})[cell] = unb
        pool.shutdown()
        stats = runner.stats

    out: dict[str, float] = {}
    tag = ".stand_only" if stand else ""  # a partial run's bookkeeping keys do not overwrite the map's
    for name, _ in configs:
        prefix = prefixes[name]
        out.update(pm.aggregate(prefix, results[name], mass))
        out[f"{prefix}{tag}.unbounded_cells"] = float(sum(unbounded[name].values()))
        out[f"{prefix}{tag}.baseline_ok"] = 1.0 if all(v for (n, _), v in base_ok.items() if n == name) else 0.0
    head = pm.config_prefix("default", True, quick) + tag
    out[f"{head}.walk_runs"] = float(stats["runs"])
    out[f"{head}.invalid_runs"] = float(stats["invalid"])
    out[f"{head}.stand_walk_falls"] = float(stats["stand_walk_falls"])
    out[f"{head}.budget_exhausted"] = 1.0 if stats["exhausted"] else 0.0
    out[f"{head}.wall_s"] = round(time.monotonic() - t_start, 1)
    stem = "push_map_quick" if quick else ("push_map_stand" if stand else "push_map")
    table = pm.table_markdown(results, mass, unbounded)
    print(table, flush=True)
    _write_docs(stem, table, results, mass, out[f"{head}.wall_s"], stats, "--quick" if quick else ("--stand" if stand else ""))
    return out


def _stand_overrides(ov: dict[str, dict[str, Any]], pm: Any) -> dict[str, dict[str, Any]]:
    out = {k: dict(v) for k, v in ov.items()}
    out.setdefault("controller", {})["start_delay"] = float(pm.stand_start_delay())
    return out


def _write_docs(stem: str, table: str, results: dict[str, Any], mass: float, wall_s: float, stats: dict[str, int],
                option: str) -> None:
    from heeltoe_walk import push_map as pm

    md = DOCS / f"{stem}.md"
    svg = DOCS / f"{stem}.svg"
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    md.write_text(
        f"# Push map{f' ({option})' if option else ''}\n\n"
        f"Written by `make bench BENCH_ARGS=\"push_map{f' {option}' if option else ''}\"` ({stamp}; "
        f"{stats['runs']} walk.py runs, {stats['invalid']} invalid and repeated, {wall_s / 60:.1f} min wall). "
        "Largest survived impulse of a 0.1 s push on base_link, bisection to 1.25 N s; in brackets the "
        f"trunk velocity change J / M (M = {mass:g} kg). Walking: the table 7.1 gait, 4 steps, pushed in step 2 "
        "(ds: the middle of DS_2; ssNN: NN % of SS_2, right foot in stance). Standing: pushed at t = 3.0 s in IDLE, "
        "must stand 3 s. See `bench/bench_push_map.py` and `heeltoe_walk/push_map.py`.\n\n"
        f"{table}\n![polar plot]({svg.name})\n")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log("matplotlib missing: no polar plot")
        return
    plt.rcParams["svg.hashsalt"] = "heeltoe-push-map"
    fig, axes = plt.subplots(1, len(results), subplot_kw={"projection": "polar"}, figsize=(5.0 * len(results), 5.2),
                             squeeze=False)
    for ax, (name, res) in zip(axes[0], results.items()):
        for label, (ang, val) in pm.polar_series(res, [*pm.INSTANTS, None]).items():
            ax.plot(ang, val, marker="o", label=label, linestyle="--" if label == "stand" else "-")
        ax.set_theta_zero_location("N")  # forward up, left to the left
        ax.set_title(f"{name}: survived impulse [N s]\n(0° forward, 90° left)", fontsize="medium")
        ax.legend(loc="lower left", bbox_to_anchor=(-0.15, -0.15), fontsize="small")
    fig.tight_layout()
    fig.savefig(svg, metadata={"Date": None})
    plt.close(fig)
    log(f"wrote {md} and {svg}")


if __name__ == "__main__":
    argv = sys.argv[1:]
    for key, value in run(quick="--quick" in argv, fresh="--fresh" in argv, stand="--stand" in argv).items():
        print(f"{key} = {value}")
