"""Tests of heeltoe_planner.zmp_interpolation: the reference ZMP (eq. 3.14-3.22, appendix A)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heeltoe_model.footstep import LEFT, RIGHT
from heeltoe_model.robot import load_robot
from heeltoe_model.walk_params import InfeasibleGaitError, PlanningError, WalkParams
from heeltoe_planner.gait import Gait, plan_gait
from heeltoe_planner.support_polygon import signed_distances
from heeltoe_planner.zmp_interpolation import (
    ZMP_MARGIN,
    cosine_equation_residual,
    interpolate_zmp,
)
from heeltoe_planner.zmp_trajectory import ZmpTrajectory

ROBOT = load_robot()
U = ROBOT.foot_width
ROUNDING = 1e-12  # [m] the ZMP touches heel/toe edges at phase boundaries (signed distance 0 up to rounding)


@st.composite
def walk_params(
    draw: st.DrawFn,
    dsr: tuple[float, float] = (0.02, 0.8),
    width: tuple[float, float] = (0.15, 0.5),
    step: tuple[float, float] = (0.0, 1.2),
) -> WalkParams:
    """Feasible walking parameters (the ranges the planner is specified for)."""
    return WalkParams(
        n_steps=draw(st.sampled_from([2, 4, 6, 8, 12])),
        step_length=draw(st.floats(*step)),
        step_time=draw(st.floats(0.3, 3.0)),
        double_support_ratio=draw(st.floats(*dsr)),
        start_time=draw(st.floats(0.1, 3.0)),
        end_time=draw(st.floats(0.1, 3.0)),
        trunk_height=0.55,
        step_width=draw(st.floats(*width)),
    )


def build(p: WalkParams, thesis_omega: bool = False) -> tuple[Gait, ZmpTrajectory]:
    gait = plan_gait(p, ROBOT)
    omega = math.pi / p.step_time if thesis_omega else None
    return gait, interpolate_zmp(gait, ROBOT, lateral_omega=omega)


# ---- 1. inside the support polygon ----------------------------------------------------------------


def check_inside(gait: Gait, traj: ZmpTrajectory) -> None:
    t = gait.sample_times()
    z = traj.evaluate(t)
    for mode in ("thesis", "hull"):
        sd = signed_distances(gait, t, z, mode)
        assert sd.min() >= -ROUNDING, f"{mode}: {sd.min()} m at t = {t[np.argmin(sd)]}"
    # the extra clearance: at mid single support the ZMP is at least ``margin`` from every edge
    mid = np.array([0.5 * (ph.t0 + ph.t1) for ph in gait.phases if ph.kind == "ss"])
    assert signed_distances(gait, mid, traj.evaluate(mid)).min() >= ZMP_MARGIN - 1e-12


def test_inside_table_7_1() -> None:
    """Table 7.1: every plan sample of the reference ZMP is inside its support polygon (both designs)."""
    for thesis in (False, True):
        check_inside(*build(WalkParams(), thesis))


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(walk_params())
def test_inside_random(p: WalkParams) -> None:
    """Random feasible parameters: every plan sample of the reference ZMP is inside its support polygon."""
    check_inside(*build(p))


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(walk_params(dsr=(0.1, 0.6), width=(0.16, 0.3), step=(0.05, 1.2)))
def test_inside_random_thesis_frequency(p: WalkParams) -> None:
    """With the thesis' lateral frequency ω3 = π/t_s (corrections needed) the corrected ZMP is inside too.

    (Walking steps only: with step_length = 0 and the thesis frequency the mid-support clearance
    drops to 3.2 mm < the 5 mm design margin -- still inside, a known limit of that option.)"""
    check_inside(*build(p, thesis_omega=True))


# ---- 2. continuity ----------------------------------------------------------------------------------


def check_continuity(gait: Gait, traj: ZmpTrajectory) -> None:
    for segs in (traj.x_segments, traj.y_segments):
        assert [s.phase_index for s in segs] == list(range(len(gait.phases)))
        for a, b in zip(segs[:-1], segs[1:]):
            tb = b.t0
            assert a.t1 == tb
            left, right = float(a.value(tb)), float(b.value(tb))  # the one-sided limits
            assert abs(left - right) <= 1e-9, (a.axis, a.kind, b.kind, tb, left, right)
            dl, dr = float(a.derivative(tb)), float(b.derivative(tb))
            assert abs(dl - dr) <= 1e-6, (a.axis, a.kind, b.kind, tb, dl, dr)
    # and the trajectory itself just left and right of every boundary
    tb = np.array([ph.t0 for ph in gait.phases[1:]])
    eps = 1e-7
    lo, hi = traj.evaluate(tb - eps), traj.evaluate(tb + eps)
    v = np.abs(traj.derivative(tb)).max()
    assert np.abs(hi - lo).max() <= 2 * eps * v + 1e-9
    dlo, dhi = traj.derivative(tb - eps), traj.derivative(tb + eps)
    a = np.abs(traj.second_derivative(np.concatenate([tb - eps, tb + eps]))).max()
    assert np.abs(dhi - dlo).max() <= 2 * eps * a + 1e-6


def test_continuity_table_7_1() -> None:
    """Table 7.1: ZMP value (1e-9 m) and slope (1e-6 m/s) agree from both sides of every phase boundary."""
    for thesis in (False, True):
        check_continuity(*build(WalkParams(), thesis))


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(walk_params())
def test_continuity_random(p: WalkParams) -> None:
    """Random feasible parameters: ZMP value and slope are continuous at every phase boundary."""
    check_continuity(*build(p))


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(walk_params(dsr=(0.1, 0.6), width=(0.16, 0.3)))
def test_continuity_random_thesis_frequency(p: WalkParams) -> None:
    """With ω3 = π/t_s and the corrections, ZMP value and slope are continuous at every phase boundary."""
    check_continuity(*build(p, thesis_omega=True))


# ---- 4. the correction ------------------------------------------------------------------------------


def check_correction(gait: Gait, traj: ZmpTrajectory) -> None:
    leaving = []
    for i, seg in enumerate(traj.segments):
        if seg.axis != "y" or seg.kind != "ss":
            assert not seg.corrected
            continue
        t = np.linspace(seg.t0, seg.t1, 401)[:-1]  # contains the vertex at the middle
        z_raw = traj.evaluate_uncorrected(t)
        if signed_distances(gait, t, z_raw).min() < -ROUNDING:
            leaving.append(i)
        if seg.corrected:
            ph = gait.phases[seg.phase_index]
            foot = ph.support_foot
            sg = 1.0 if foot.y > 0 else -1.0
            T = seg.t1 - seg.t0
            # δ = corrected - uncorrected: zero value and slope at both ends (appendix A, property 2)
            for tb in (seg.t0, seg.t1):
                assert abs(float(seg.value(tb) - seg.value(tb, corrected=False))) < 1e-12
                assert abs(float(seg.derivative(tb) - seg.derivative(tb, corrected=False))) < 1e-12
            # a quartic: its fifth derivative vanishes -> δ(τ) = c τ²(T-τ)² exactly
            tau = np.linspace(0.0, T, 9)
            delta = seg.value(seg.t0 + tau) - seg.value(seg.t0 + tau, corrected=False)
            np.testing.assert_allclose(delta, seg.correction * tau**2 * (T - tau) ** 2, atol=1e-12)
            # the corrected extreme is the target, ``margin`` inside the outer edge
            dense = np.linspace(seg.t0, seg.t1, 8001)
            y = seg.value(dense)
            outer = foot.y + sg * 0.5 * U
            assert sg * (outer - (y.max() if sg > 0 else y.min())) == pytest.approx(traj.margin, abs=1e-7)
    assert traj.corrected_segments == leaving


def test_correction_table_7_1() -> None:
    """Table 7.1: the correction is applied exactly where the uncorrected quadratic leaves the foot
    (ω3 = π/t_s: all 12 SS; default: none)."""
    gait, traj = build(WalkParams(), thesis_omega=True)
    check_correction(gait, traj)
    assert traj.corrected_phases == [ph.index for ph in gait.phases if ph.kind == "ss"]
    gait, traj = build(WalkParams())
    check_correction(gait, traj)
    assert traj.corrected_segments == []


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(walk_params(dsr=(0.1, 0.6), width=(0.16, 0.3)))
def test_correction_random_thesis_frequency(p: WalkParams) -> None:
    """Random parameters, ω3 = π/t_s: corrected segments are exactly those whose quadratic leaves the foot."""
    check_correction(*build(p, thesis_omega=True))


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(walk_params())
def test_correction_random_default(p: WalkParams) -> None:
    """Random parameters, default design: corrected segments are exactly those whose quadratic leaves
    the foot -- which for the default design means none: its parabola keeps at least the clearance
    ``margin`` from the outer edge uncorrected (checked directly, so the test is not vacuous), and
    the trajectory is then the uncorrected one."""
    gait, traj = build(p)
    check_correction(gait, traj)
    assert traj.corrected_segments == []
    for seg in traj.y_segments:
        if seg.kind != "ss":
            continue
        foot = gait.phases[seg.phase_index].support_foot
        sg = 1.0 if foot.y > 0 else -1.0
        t = np.linspace(seg.t0, seg.t1, 401)
        y = np.asarray(seg.value(t, corrected=False), dtype=float)
        assert np.min(sg * (foot.y + sg * 0.5 * U - y)) >= traj.margin - 1e-9
        np.testing.assert_array_equal(seg.value(t), seg.value(t, corrected=False))


def test_uncorrected_thesis_design_leaves_foot() -> None:
    """Table 7.1 with ω3 = π/t_s: without the correction the parabolas leave the foot (fig. 7.3a) — nothing is clipped."""
    gait, traj = build(WalkParams(), thesis_omega=True)
    t = gait.sample_times()
    assert signed_distances(gait, t, traj.evaluate_uncorrected(t)).min() < -0.05
    raw = interpolate_zmp(gait, ROBOT, lateral_omega=math.pi, correct=False)
    np.testing.assert_array_equal(raw.evaluate(t), traj.evaluate_uncorrected(t))
    assert raw.corrected_segments == []


# ---- the thesis' equations ---------------------------------------------------------------------------


def test_cosine_segments_satisfy_eq_3_16_3_17_3_19() -> None:
    """Every cosine piece is eq. 3.16 (SS, T = t_ss), 3.17 (DS, T = t_ds) or 3.19: over its whole
    interval it equals O + (x_a - O) cos(ωτ) + (v_a / ω) sin(ωτ) with its parameters (sampled
    densely through ``evaluate``, not its coefficients), and in x it runs between the gait's via
    points (eq. 3.14: SS heel -> toe of the support foot, DS rear toe -> front heel; 3.16/3.17's
    residual evaluated with them, not with the segment's own end value)."""
    p = WalkParams()
    gait, traj = build(p)
    n_x = 0
    for seg in traj.segments:
        if seg.form != "cosine":
            continue
        T = seg.t1 - seg.t0
        want_T = {"ss": p.t_ss, "ds": p.t_ds, "start": p.start_time}[seg.kind]
        assert T == pytest.approx(want_T)
        offset = seg.params["O"] if seg.axis == "x" else seg.params["O3"]
        omega = seg.params["omega"] if seg.axis == "x" else seg.params["omega3"]
        x_a, v_a = float(seg.value(seg.t0)), float(seg.derivative(seg.t0))
        tau = np.linspace(0.0, T, 201)
        closed = offset + (x_a - offset) * np.cos(omega * tau) + (v_a / omega) * np.sin(omega * tau)
        np.testing.assert_allclose(seg.value(seg.t0 + tau), closed, atol=1e-9)
        if seg.axis == "x":
            ph = gait.phases[seg.phase_index]
            if ph.kind == "ss" and not ph.last_step:
                via = (ph.support_foot.heel_x(ROBOT), ph.support_foot.toe_x(ROBOT))
            elif ph.kind == "ds" and not ph.last_step and ph.rear is not None:
                via = (ph.rear.toe_x(ROBOT), ph.front.heel_x(ROBOT))
            else:
                continue
            assert x_a == pytest.approx(via[0], abs=1e-12)
            assert abs(cosine_equation_residual(via[0], 0.0, via[1], offset, omega, T)) < 1e-12
            assert omega < 2 * math.pi / T  # "this equation should yield ω1 < 2π/t_ss"
            assert v_a == 0.0 and abs(float(seg.derivative(seg.t1))) < 1e-12
            n_x += 1
        else:
            assert offset == 0.0  # O3 on the mid line between the feet
    assert n_x >= 2 * p.n_steps - 2


def test_via_points_eq_3_14() -> None:
    """The via points of 3.14: SS x heel -> toe, DS x rear toe -> front heel, y on the inset inner edges."""
    p = WalkParams()
    gait, traj = build(p)
    m = traj.lateral_inset
    d_via = 0.5 * (p.step_width - U) + m
    for xs, ys in zip(traj.x_segments, traj.y_segments):
        ph = gait.phases[xs.phase_index]
        x0, x1 = float(xs.value(ph.t0)), float(xs.value(ph.t1))
        y0, y1 = float(ys.value(ph.t0)), float(ys.value(ph.t1))
        if ph.kind == "ss":
            foot = ph.support_foot
            sg = 1.0 if foot.side == LEFT else -1.0
            assert x0 == pytest.approx(foot.heel_x(ROBOT), abs=1e-12)
            assert x1 == pytest.approx(foot.x if ph.last_step else foot.toe_x(ROBOT), abs=1e-12)
            assert y0 == pytest.approx(sg * d_via, abs=1e-12) and y1 == pytest.approx(sg * d_via, abs=1e-12)
        elif ph.kind == "ds" and not ph.last_step:
            sg = 1.0 if ph.front.side == LEFT else -1.0
            assert x0 == pytest.approx(ph.rear.toe_x(ROBOT), abs=1e-12)
            assert x1 == pytest.approx(ph.front.heel_x(ROBOT), abs=1e-12)
            assert y0 == pytest.approx(-sg * d_via, abs=1e-12) and y1 == pytest.approx(sg * d_via, abs=1e-12)


def test_default_vertex_on_foot_centre_line() -> None:
    """Default design (table 7.1): the single-support parabola's vertex is on the support foot's centre line."""
    p = WalkParams()
    gait, traj = build(p)
    for seg in traj.y_segments:
        if seg.kind == "ss":
            foot = gait.phases[seg.phase_index].support_foot
            assert float(seg.value(0.5 * (seg.t0 + seg.t1), corrected=False)) == pytest.approx(foot.y, abs=1e-12)


def test_start_and_end_at_rest() -> None:
    """The ZMP starts between the feet at rest and ends between the final feet, slope -> 0 (eq. 3.22, A.2)."""
    p = WalkParams()
    gait, traj = build(p)
    np.testing.assert_allclose(traj.evaluate(0.0), [[0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(traj.derivative(0.0), [[0.0, 0.0]], atol=1e-15)
    end = traj.evaluate(gait.duration)[0]
    assert end[0] == pytest.approx((p.n_steps - 1) * p.step_length, abs=1e-12)
    assert abs(end[1]) == pytest.approx(traj.end_residual, rel=1e-9)
    assert traj.end_residual < 1e-3
    seg = traj.y_segments[-1]
    assert seg.form == "exponential" and seg.params["alpha"] > 0.0
    assert abs(traj.derivative(gait.duration)[0, 1]) == pytest.approx(seg.params["alpha"] * traj.end_residual, rel=1e-9)


def test_derivatives_match_finite_differences() -> None:
    """derivative and second_derivative equal central differences of evaluate away from the phase boundaries."""
    gait, traj = build(WalkParams(), thesis_omega=True)
    t = gait.sample_times()[1:-1]
    # knots: the phase boundaries and the end of the start phase's rest (second derivative jumps)
    tb = np.array([ph.t0 for ph in gait.phases] + [s.t0 + s.params.get("tau_d", 0.0) for s in traj.segments])
    t = t[np.min(np.abs(t[:, None] - tb[None, :]), axis=1) > 1e-3]
    h = 1e-5
    fd1 = (traj.evaluate(t + h) - traj.evaluate(t - h)) / (2 * h)
    np.testing.assert_allclose(traj.derivative(t), fd1, atol=1e-6)
    fd2 = (traj.derivative(t + h) - traj.derivative(t - h)) / (2 * h)
    np.testing.assert_allclose(traj.second_derivative(t), fd2, atol=1e-4)


def test_infeasible_lateral_frequency() -> None:
    """lateral_omega outside (0, π/t_ds) is refused with InfeasibleGaitError naming it and the limit."""
    gait = plan_gait(WalkParams(), ROBOT)
    with pytest.raises(InfeasibleGaitError, match=r"lateral_omega = 40.0 rad/s must lie in \(0, π / t_ds"):
        interpolate_zmp(gait, ROBOT, lateral_omega=40.0)


def test_evaluate_outside_plan() -> None:
    """Evaluating the ZMP outside [0, duration] raises PlanningError."""
    gait, traj = build(WalkParams())
    with pytest.raises(PlanningError, match="outside the plan"):
        traj.evaluate(np.array([gait.duration + 1.0]))


def test_feet_sides() -> None:
    """The first single support is on the left foot (the right one moves first) and the ZMP goes there."""
    gait, traj = build(WalkParams())
    ss1 = gait.phases[1]
    assert ss1.support == LEFT and ss1.swing == RIGHT
    assert traj.evaluate(0.5 * (ss1.t0 + ss1.t1))[0, 1] > 0.0


def test_chapter_3_figures_written(tmp_path) -> None:  # noqa: ANN001
    """The figure functions for 7.1-7.4 write PNG files (header checked) for table 7.1."""
    from heeltoe_planner import figures

    gait, traj = build(WalkParams(), thesis_omega=True)
    paths = [tmp_path / f"{k}.png" for k in range(4)]
    figures.fig_gait(gait, paths[0])
    figures.fig_bounds(gait, paths[1])
    figures.fig_zmp_xy(gait, traj, paths[2], default=build(WalkParams())[1])
    figures.fig_zmp_time(gait, traj, paths[3])
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_chapter_3_figures_plot_the_plans_data(tmp_path, monkeypatch) -> None:  # noqa: ANN001
    """What fig_zmp_xy / fig_zmp_time / fig_com draw is the plan's data: the ZMP curves' points
    equal ``traj.evaluate`` (and the default design's), the trunk/ZMP curves of fig_com equal the
    plan's arrays, and each PNG is not blank (more than one colour)."""
    import matplotlib.figure
    import matplotlib.image

    from heeltoe_planner import figures
    from heeltoe_planner.plan import make_plan

    drawn: list[matplotlib.figure.Figure] = []
    real_savefig = matplotlib.figure.Figure.savefig

    def keep(fig, *a, **kw):  # noqa: ANN001, ANN002, ANN003, ANN202
        drawn.append(fig)
        return real_savefig(fig, *a, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)

    def lines(fig):  # noqa: ANN001, ANN202
        return {ln.get_label(): np.column_stack([ln.get_xdata(), ln.get_ydata()]) for ax in fig.axes for ln in ax.lines}

    gait, traj = build(WalkParams(), thesis_omega=True)
    dflt = build(WalkParams())[1]
    t = gait.sample_times()
    z, zd = traj.evaluate(t), dflt.evaluate(t)
    figures.fig_zmp_xy(gait, traj, tmp_path / "xy.png", default=dflt)
    got = lines(drawn[-1])
    np.testing.assert_allclose(got[f"ω3 = {traj.lateral_omega:.2f} rad/s"], z, atol=1e-12)
    np.testing.assert_allclose(got[f"default design (ω3 = {dflt.lateral_omega:.2f})"], zd, atol=1e-12)
    figures.fig_zmp_time(gait, traj, tmp_path / "t.png", default=dflt)
    got = lines(drawn[-1])
    for row, name in enumerate(("x", "y")):
        label = f"{name}_zmp, ω3 = {traj.lateral_omega:.2f} rad/s"
        np.testing.assert_allclose(got[label], np.column_stack([t, z[:, row]]), atol=1e-12)
    plan = make_plan(WalkParams(n_steps=2), ROBOT, whole_body=False)
    figures.fig_com(plan, tmp_path / "com.png")
    got = lines(drawn[-1])
    for row, name in enumerate(("x", "y")):
        np.testing.assert_allclose(got[f"trunk {name}"], np.column_stack([plan.t, plan.trunk_pos[:, row]]), atol=1e-12)
        np.testing.assert_allclose(got[f"ZMP {name}"], np.column_stack([plan.t, plan.zmp[:, row]]), atol=1e-12)
    for name in ("xy.png", "t.png", "com.png"):
        img = matplotlib.image.imread(tmp_path / name)
        assert len(np.unique(img.reshape(-1, img.shape[-1]), axis=0)) > 10
