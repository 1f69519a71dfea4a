"""Realism benchmark (issue #16, ``make bench BENCH_ARGS=realism``): how much imperfection the
table 7.1 walk takes, without ground truth in the loop.

Every cell is a 12-step table 7.1 walk IN PROCESS (:func:`heeltoe_walk.episode.in_process_walk`: planner core ->
controller core -> backend, the lockstep nodes' tick protocol; the README's node walks agree with
it within ~1 mm) with the controller on ``trunk_state_source = estimator`` and
``config/controller.yaml`` otherwise, the sim's sensors through :class:`SensorPipeline` and its
robot mismatched by :func:`true_robot` (the controller keeps the nominal robot.yaml):

* sensor noise {ideal, nominal, 3x nominal} x trunk mass {-10 %, 0, +10 %} x trunk COM x-offset
  {-2, 0, +2 cm} x engine {PyBullet, MuJoCo} (54 cells);
* friction mu {0.5, 1.0} and sensor delay {0, 1, 2 ticks} at nominal noise elsewhere (PyBullet).

MuJoCo cells run the same controller configuration (``MUJOCO_PROFILE`` is empty since the MuJoCo
backend's constraint servo, docs/results.md "MuJoCo"); the MuJoCo backend's servo and contacts
are modelled differently from Bullet's (see ``heeltoe_sim.mujoco_backend``).

Keys: ``realism.cells_walked``, ``realism.cells_total``, one ``realism.cell.<name>`` per cell
(walked 1/0, ZMP RMS x / y [mm], final position error [cm], estimation drift [mm] at the end),
``controller.estimator_us`` (p50 over the nominal PyBullet cell), ``sim.physics_steps_per_s`` /
``sim.mujoco_physics_steps_per_s`` (both backends standing, side by side); the table is written
to ``bench/realism.md`` and printed.  ``HEELTOE_REALISM=quick`` runs 4 cells only (a smoke run).
``walk.mujoco_real_time_factor``: one 12-step lockstep node walk on MuJoCo (walk.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

MUJOCO_PROFILE: dict[str, Any] = {}  # the same controller configuration on both engines (docs/results.md, "MuJoCo")
STEPS = 12


class Cell(NamedTuple):  # (not a dataclass: bench/run.py loads this file without registering it)
    engine: str = "pybullet"
    noise: float = 1.0  # x nominal (0 = ideal)
    mass: float = 0.0  # trunk mass change [-]
    com_x: float = 0.0  # [m]
    friction: float | None = None
    delay: int = 0

    @property
    def name(self) -> str:
        noise = "ideal" if self.noise == 0.0 else ("nominal" if self.noise == 1.0 else f"{self.noise:g}x")
        parts = [self.engine, noise, f"mass{self.mass * 100:+.0f}pct", f"com{self.com_x * 100:+.0f}cm"]
        if self.friction is not None:
            parts.append(f"mu{self.friction:g}")
        if self.delay:
            parts.append(f"delay{self.delay}")
        return ".".join(parts)


def cells(quick: bool = False) -> list[Cell]:
    if quick:
        return [Cell(), Cell(noise=3.0, mass=0.1, com_x=0.02), Cell(engine="mujoco"), Cell(delay=2)]
    out = [
        Cell(engine=e, noise=n, mass=m, com_x=c)
        for e in ("pybullet", "mujoco") for n in (0.0, 1.0, 3.0) for m in (-0.1, 0.0, 0.1) for c in (-0.02, 0.0, 0.02)
    ]
    out += [Cell(friction=mu) for mu in (0.5, 1.0)]
    out += [Cell(delay=d) for d in (0, 1, 2)]
    return out


def walk_cell(cell: Cell) -> dict[str, Any]:
    from heeltoe_sim.engines import make_backend
    from heeltoe_sim.realism import ModelMismatch, SensorModel, SensorPipeline, true_robot
    from heeltoe_walk.episode import in_process_walk, table_plan

    mismatch = ModelMismatch(trunk_mass_scale=1.0 + cell.mass, trunk_com_shift=(cell.com_x, 0.0, 0.0),
                             ground_friction=cell.friction)
    sensors = SensorModel.nominal(cell.noise, delay_ticks=cell.delay) if cell.noise else SensorModel(delay_ticks=cell.delay)

    class Backend:
        """The engine's backend for the mismatched robot, its observations through the sensors."""

        def __init__(self, robot: Any, physics_rate_hz: float, control_rate_hz: float, **kw: Any) -> None:
            self._b = make_backend(cell.engine, true_robot(robot, mismatch), physics_rate_hz=physics_rate_hz,
                                   control_rate_hz=control_rate_hz, **kw)
            self._s = SensorPipeline(sensors, self._b.control_period)

        def reset(self) -> Any:
            return self._s.reset(self._b.reset())

        def step(self, cmd: Any) -> Any:
            return self._s.apply(self._b.step(cmd))

        def push(self, *a: Any) -> None:
            self._b.push(*a)

        def close(self) -> None:
            self._b.close()

    drift: list[float] = []
    cost: list[float] = []

    def watch(ctrl: Any, obs: Any, out: Any, t: float) -> None:
        """After each tick: the estimator's drift from the true trunk position and its cost."""
        if ctrl.estimate is not None:
            drift.append(float(np.linalg.norm(ctrl.estimate[1] - obs.base_position)))
            cost.append(ctrl.estimator.last_us)

    ctrl = {"trunk_state_source": "estimator"} | (MUJOCO_PROFILE if cell.engine == "mujoco" else {})
    res = in_process_walk(table_plan({"n_steps": STEPS}), ctrl, backend_factory=Backend, post_hook=watch).figures
    return {
        "walked": 1 if res["fell_at"] is None else 0,
        "zmp_rms_x_mm": res["zmp_rms_mm"][0],
        "zmp_rms_y_mm": res["zmp_rms_mm"][1],
        "final_error_cm": res["final_err_cm"],
        "estimation_drift_mm": round(1e3 * drift[-1], 2) if drift else None,
        "fell_at_s": res["fell_at"],
        "_estimator_us_p50": float(np.median(cost)) if cost else None,
    }


def physics_rates(n_ticks: int = 400) -> dict[str, float]:
    from heeltoe_model.robot import load_robot
    from heeltoe_sim.engines import make_backend

    robot = load_robot()
    out = {}
    for engine, key in (("pybullet", "sim.physics_steps_per_s"), ("mujoco", "sim.mujoco_physics_steps_per_s")):
        sim = make_backend(engine, robot)
        try:
            sim.reset()
            t0 = time.perf_counter()
            for _ in range(n_ticks):
                sim.step(None)
            out[key] = round(n_ticks * sim.substeps / (time.perf_counter() - t0), 1)
        finally:
            sim.close()
    return out


def mujoco_node_walk() -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        args = ["--param", "sim.physics_engine:=mujoco"]
        for k, v in MUJOCO_PROFILE.items():
            args += ["--param", f"controller.{k}:={str(v).lower()}"]
        subprocess.run(
            [sys.executable, str(ROOT / "walk.py"), "--no-compare", "--no-gif", "--quiet", "--out", tmp, *args],
            capture_output=True, text=True, timeout=1800, cwd=ROOT, env=dict(os.environ),
        )
        path = (Path(tmp) / "latest").resolve() / "summary.json"
        if not path.is_file():
            return {"walk.mujoco_completed": 0.0}
        summary = json.loads(path.read_text())
    m = summary["walks"]["heel_toe"].get("metrics", {})
    rtf = m.get("real_time_factor")
    return {
        "walk.mujoco_completed": 1.0 if summary.get("ok") else 0.0,
        "walk.mujoco_real_time_factor": round(float(rtf), 3) if rtf is not None else float("nan"),
    }


def table(rows: list[tuple[Cell, dict[str, Any]]]) -> str:
    lines = [
        f"| cell | walked {STEPS} steps | ZMP RMS x / y [mm] | final position error [cm] | estimation drift [mm] |",
        "|---|---|---|---|---|",
    ]
    for c, r in rows:
        walked = "yes" if r["walked"] else f"no (fell at {r['fell_at_s']:.2f} s)"
        lines.append(f"| {c.name} | {walked} | {r['zmp_rms_x_mm']} / {r['zmp_rms_y_mm']} | "
                     f"{r['final_error_cm']} | {r['estimation_drift_mm']} |")
    return "\n".join(lines) + "\n"


def run() -> dict[str, Any]:
    quick = os.environ.get("HEELTOE_REALISM", "") == "quick"
    out: dict[str, Any] = {}
    out.update(physics_rates())
    rows = []
    for c in cells(quick):
        t0 = time.perf_counter()
        r = walk_cell(c)
        us = r.pop("_estimator_us_p50")
        if c == Cell():
            out["controller.estimator_us"] = round(us, 1) if us is not None else None
        rows.append((c, r))
        out[f"realism.cell.{c.name}"] = r
        print(f"  {c.name}: {r} ({time.perf_counter() - t0:.0f} s)", flush=True)
    out["realism.cells_walked"] = sum(r["walked"] for _, r in rows)
    out["realism.cells_total"] = len(rows)
    md = table(rows)
    (ROOT / "bench" / ("realism_quick.md" if quick else "realism.md")).write_text(md)
    print(md)
    if not quick:
        out.update(mujoco_node_walk())
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
