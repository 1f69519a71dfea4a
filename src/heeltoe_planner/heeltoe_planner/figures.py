"""Thesis chapter-7 figures for the table 7.1 walk (matplotlib, Agg backend, PNG files).

``python -m heeltoe_planner.figures --out DIR`` writes

* fig7_1_gait.png           footsteps: x of each foot vs time (eq. 3.1-3.2) and the footprints;
* fig7_2_zmp_bounds.png     (a) time-domain ZMP bounds (3.4-3.12), (b) support polygons in x-y;
* fig7_3_zmp_xy.png         ZMP in the x-y plane (a) before, (b) after the appendix-A correction;
* fig7_4_zmp_time.png       ZMP vs time (a) before, (b) after the correction, with the bounds;
  both drawn with the thesis' lateral frequency ω3 = π / t_s (where the parabolas overshoot the
  foot, as in the thesis), with the default design of :func:`interpolate_zmp` dashed;
* fig7_5_com.png            COM x/y and feet z, if :mod:`heeltoe_planner.plan` can make a plan
                            (see :func:`extra_figures`; otherwise skipped with a note).

:func:`extra_figures` is the hook for figures needing the full plan (chapter 4 onwards).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from heeltoe_model.footstep import LEFT, RIGHT  # noqa: E402
from heeltoe_model.robot import RobotParams, load_robot  # noqa: E402
from heeltoe_model.walk_params import WalkParams  # noqa: E402
from heeltoe_planner.gait import Gait, plan_gait  # noqa: E402
from heeltoe_planner.support_polygon import phase_polygons, signed_distances, zmp_bounds_array  # noqa: E402
from heeltoe_planner.zmp_interpolation import interpolate_zmp  # noqa: E402
from heeltoe_planner.zmp_trajectory import ZmpTrajectory  # noqa: E402

COLORS = {LEFT: "tab:blue", RIGHT: "tab:red"}
NAMES = {LEFT: "left", RIGHT: "right"}


def _shade_phases(ax: Any, gait: Gait) -> None:
    for ph in gait.phases:
        if ph.kind == "ds":
            ax.axvspan(ph.t0, ph.t1, color="0.85", lw=0)
        elif ph.kind in ("start", "end"):
            ax.axvspan(ph.t0, ph.t1, color="0.93", lw=0)


def fig_gait(gait: Gait, path: Path) -> None:
    """Figure 7.1: x_left(t), x_right(t) (the Heaviside model) and the footprints."""
    t = gait.sample_times()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7))
    _shade_phases(ax1, gait)
    for side in (LEFT, RIGHT):
        x = [gait.foot_at(side, float(ti)).x for ti in t]
        ax1.step(t, x, where="post", color=COLORS[side], label=f"x_{NAMES[side]} (eq. 3.{1 if side == LEFT else 2})")
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("footstep x [m]")
    ax1.set_title("Fig. 7.1 gait: footstep the foot stands on / heads to (grey: double support)")
    ax1.legend(loc="upper left")
    for side in (LEFT, RIGHT):
        for k, fs in enumerate(gait.footsteps[side]):
            c = fs.corners(gait.robot)
            ax2.fill(c[:, 0], c[:, 1], facecolor=COLORS[side], alpha=0.25, edgecolor=COLORS[side])
            ax2.plot(fs.x, fs.y, "+", color=COLORS[side])
            ax2.annotate(str(k), (fs.x, fs.y), textcoords="offset points", xytext=(0, 5), fontsize=7, ha="center")
    _plan_view(ax2, "footprints in odom (blue left, red right; numbers: footstep index)")
    _save(fig, path)


def fig_bounds(gait: Gait, path: Path) -> None:
    """Figure 7.2: (a) time-domain bounds (eq. 3.4-3.12), (b) support polygons (3.8/3.13) in x-y."""
    t = gait.sample_times()
    b = zmp_bounds_array(gait, t)
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(12, 10), gridspec_kw={"height_ratios": [1, 1, 1.1]})
    for ax, lo, hi, name in ((ax1, b[0], b[1], "x"), (ax2, b[2], b[3], "y")):
        _shade_phases(ax, gait)
        ax.plot(t, hi, "r-", lw=1, label=f"{name}_upper")
        ax.plot(t, lo, "b-", lw=1, label=f"{name}_lower")
        ax.set_ylabel(f"{name} [m]")
        ax.legend(loc="upper left", fontsize=8)
    ax1.set_title("Fig. 7.2a ZMP bounds vs time (eq. 3.4-3.12)")
    ax2.set_xlabel("t [s]")
    _polys(ax3, gait, lw=0.8)
    _plan_view(ax3, "Fig. 7.2b support polygons (blue SS, red DS / start)")
    ax3.set_xlim(-0.3, min(3.4, gait.footsteps[LEFT][-1].x + 0.3))
    _save(fig, path)


def _polys(ax: Any, gait: Gait, lw: float = 0.6) -> None:
    """The "thesis" support polygon of every phase (blue SS, red the others)."""
    for ph, poly in zip(gait.phases, phase_polygons(gait, "thesis")):
        closed = np.vstack([poly, poly[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color="b" if ph.kind == "ss" else "r", lw=lw)


def _plan_view(ax: Any, title: str) -> None:
    """An x-y axes in odom at equal scale."""
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m] (left)")
    ax.set_title(title)


def _save(fig: Any, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_zmp_xy(gait: Gait, traj: ZmpTrajectory, path: Path, default: ZmpTrajectory | None = None) -> None:
    """Figure 7.3: the ZMP in the x-y plane before / after the appendix-A correction.

    ``traj`` is drawn before / after its correction; ``default`` (if given) is overlaid dashed.
    """
    t = gait.sample_times()
    fig, axes = plt.subplots(2, 1, figsize=(12, 7), sharex=True)
    for ax, corrected in zip(axes, (False, True)):
        z = traj.evaluate(t) if corrected else traj.evaluate_uncorrected(t)
        sd = signed_distances(gait, t, z, "thesis")
        _polys(ax, gait)
        ax.plot(z[:, 0], z[:, 1], "k-", lw=1, label=f"ω3 = {traj.lateral_omega:.2f} rad/s")
        if default is not None and corrected:
            zd = default.evaluate(t)
            ax.plot(zd[:, 0], zd[:, 1], "--", color="tab:green", lw=1, label=f"default design (ω3 = {default.lateral_omega:.2f})")
        out = sd < -1e-9
        ax.plot(z[out, 0], z[out, 1], ".", color="orange", ms=3, label=f"outside ({out.sum()} samples)")
        ax.set_aspect("equal")
        ax.set_ylabel("y [m]")
        ax.legend(loc="upper right", fontsize=8)
        ax.set_title(
            f"Fig. 7.3{'b' if corrected else 'a'} ZMP {'after' if corrected else 'before'} correction; "
            f"min signed distance {sd.min() * 1e3:.2f} mm"
        )
    axes[1].set_xlim(-0.3, min(3.0, gait.footsteps[LEFT][-1].x + 0.3))
    axes[1].set_xlabel("x [m]")
    _save(fig, path)


def fig_zmp_time(gait: Gait, traj: ZmpTrajectory, path: Path, default: ZmpTrajectory | None = None) -> None:
    """Figure 7.4: ZMP x and y vs time before / after the correction, with the bounds."""
    t = gait.sample_times()
    b = zmp_bounds_array(gait, t)
    fig, axes = plt.subplots(2, 2, figsize=(13, 7), sharex=True)
    for col, corrected in enumerate((False, True)):
        z = traj.evaluate(t) if corrected else traj.evaluate_uncorrected(t)
        for row, (lo, hi, name) in enumerate(((b[0], b[1], "x"), (b[2], b[3], "y"))):
            ax = axes[row, col]
            _shade_phases(ax, gait)
            ax.plot(t, hi, "r-", lw=0.7)
            ax.plot(t, lo, "b-", lw=0.7)
            ax.plot(t, z[:, row], "k-", lw=1, label=f"{name}_zmp, ω3 = {traj.lateral_omega:.2f} rad/s")
            if default is not None and corrected:
                ax.plot(t, default.evaluate(t)[:, row], "--", color="tab:green", lw=1, label="default design")
            ax.legend(loc="upper left", fontsize=7)
            ax.set_ylabel(f"{name} [m]")
            if row == 0:
                ax.set_title(f"Fig. 7.4{'b' if corrected else 'a'} ZMP {'after' if corrected else 'before'} correction")
        axes[1, col].set_xlabel("t [s]")
    _save(fig, path)


def fig_com(plan: Any, path: Path) -> None:
    """Figure 7.5: (a) COM (trunk) x and y, (b) z of the feet, from a :class:`heeltoe_planner.plan.Plan`."""
    t = np.asarray(plan.t)
    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True)
    _shade_phases(axes[0], plan.gait)
    axes[0].plot(t, plan.trunk_pos[:, 0], "k-", label="trunk x")
    axes[0].plot(t, plan.zmp[:, 0], "g--", lw=0.8, label="ZMP x")
    axes[0].set_ylabel("x [m]")
    axes[0].legend(loc="upper left", fontsize=8)
    axes[0].set_title("Fig. 7.5a COM (trunk) trajectory")
    _shade_phases(axes[1], plan.gait)
    axes[1].plot(t, plan.trunk_pos[:, 1], "k-", label="trunk y")
    axes[1].plot(t, plan.zmp[:, 1], "g--", lw=0.8, label="ZMP y")
    axes[1].set_ylabel("y [m]")
    axes[1].legend(loc="upper left", fontsize=8)
    _shade_phases(axes[2], plan.gait)
    for side in (LEFT, RIGHT):
        axes[2].plot(t, plan.sole[side][:, 2], color=COLORS[side], label=f"{NAMES[side]} sole z")
    axes[2].set_ylabel("z [m]")
    axes[2].set_xlabel("t [s]")
    axes[2].legend(loc="upper left", fontsize=8)
    axes[2].set_title("Fig. 7.5b feet z")
    _save(fig, path)


# figures drawn from a full plan: name -> function(plan, path); other modules may add entries
PLAN_FIGURES: dict[str, Callable[[Any, Path], None]] = {"fig7_5_com.png": fig_com}


def extra_figures(plan: Any, out_dir: Path) -> list[Path]:
    """Hook: draw every figure of :data:`PLAN_FIGURES` from a full plan into ``out_dir``."""
    paths = []
    for name, fn in PLAN_FIGURES.items():
        path = Path(out_dir) / name
        fn(plan, path)
        paths.append(path)
    return paths


def make_figures(out_dir: Path, params: WalkParams | None = None, robot: RobotParams | None = None) -> list[Path]:
    """Write the chapter-7 figures for ``params`` (default table 7.1) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    params = WalkParams() if params is None else params
    robot = load_robot() if robot is None else robot
    gait = plan_gait(params, robot)
    default = interpolate_zmp(gait, robot)
    # figures 7.3 / 7.4 show the thesis' situation: with the lateral frequency ω3 = π / t_s the
    # single-support parabolas leave the foot and get the appendix-A correction
    traj = interpolate_zmp(gait, robot, lateral_omega=math.pi / params.step_time)
    paths = [out / "fig7_1_gait.png", out / "fig7_2_zmp_bounds.png", out / "fig7_3_zmp_xy.png", out / "fig7_4_zmp_time.png"]
    fig_gait(gait, paths[0])
    fig_bounds(gait, paths[1])
    fig_zmp_xy(gait, traj, paths[2], default)
    fig_zmp_time(gait, traj, paths[3], default)
    try:
        from heeltoe_planner.plan import make_plan

        plan = make_plan(params, robot)
    except Exception as err:  # the plan is another module's; the ch. 3 figures do not depend on it
        print(f"note: figure 7.5 skipped, heeltoe_planner.plan could not make a plan: {type(err).__name__}: {err}")
    else:
        paths += extra_figures(plan, out)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Write thesis figures 7.1-7.5 (table 7.1 walk) as PNG files.")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    args = parser.parse_args(argv)
    for p in make_figures(args.out):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
