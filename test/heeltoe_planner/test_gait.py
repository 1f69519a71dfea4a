"""Tests of heeltoe_planner.gait: footsteps (eq. 3.1-3.3) and the phase timeline (section 2.3)."""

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

ROBOT = load_robot()


@st.composite
def walk_params(draw: st.DrawFn) -> WalkParams:
    """Feasible walking parameters (the ranges the planner is specified for)."""
    return WalkParams(
        n_steps=draw(st.sampled_from([2, 4, 6, 8, 12])),
        step_length=draw(st.floats(0.0, 1.2)),
        step_time=draw(st.floats(0.3, 3.0)),
        double_support_ratio=draw(st.floats(0.02, 0.8)),
        start_time=draw(st.floats(0.1, 3.0)),
        end_time=draw(st.floats(0.1, 3.0)),
        trunk_height=draw(st.floats(0.3, 0.65)),
        step_width=draw(st.floats(ROBOT.foot_width + 0.003, 0.5)),
    )


def heaviside(x: np.ndarray) -> np.ndarray:
    """u(x) with u(0) = 1."""
    return (np.asarray(x) >= 0.0).astype(float)


def thesis_x(side: str, tau: np.ndarray, p: WalkParams) -> np.ndarray:
    """Eq. (3.1) (left) and (3.2) (right), literally, at thesis time τ."""
    n, l_step, t_s = p.n_steps, p.step_length, p.step_time
    x = np.zeros_like(tau)
    for i in range(1, n // 2):
        k = 2 * i if side == LEFT else 2 * i + 1
        x += 2.0 * l_step * heaviside(tau - k * t_s)
    x += l_step * heaviside(tau - (n if side == LEFT else 1) * t_s)
    return x


def check_footsteps(p: WalkParams) -> None:
    gait = plan_gait(p, ROBOT)
    t = gait.sample_times()
    # thesis time τ = t - t_start + t_s (the jump of step k at the lift-off of SS_k); avoid
    # sampling exactly at a jump, where the float comparison is ill-defined
    tau = t - p.start_time + p.step_time
    frac = np.abs(tau / p.step_time - np.round(tau / p.step_time))
    t, tau = t[frac > 1e-9], tau[frac > 1e-9]
    for side in (LEFT, RIGHT):
        poses = gait.foot_poses(side, t)
        np.testing.assert_allclose(poses[:, 0], thesis_x(side, tau, p), atol=1e-9)
        assert set(poses[:, 1]) == {(0.5 if side == LEFT else -0.5) * p.step_width}
        for k in range(0, len(t), 97):  # the scalar foot_at agrees with the vectorised one
            f = gait.foot_at(side, float(t[k]))
            assert (f.x, f.y, f.yaw) == tuple(poses[k])
    # right foot first, feet alternate, the walk stops with the left foot
    swings = [ph.swing for ph in gait.phases if ph.kind == "ss"]
    assert swings == [RIGHT if k % 2 == 0 else LEFT for k in range(p.n_steps)]
    # first and last steps l_step, the others 2 l_step; both feet end at (N - 1) l_step exactly
    moves = [ph.swing_to.x - ph.swing_from.x for ph in gait.phases if ph.kind == "ss"]
    expected = [p.step_length] + [2.0 * p.step_length] * (p.n_steps - 2) + [p.step_length]
    np.testing.assert_allclose(moves, expected, atol=1e-12)
    last = gait.phases[-1].feet
    assert last[LEFT].x == last[RIGHT].x
    assert last[LEFT].x == pytest.approx((p.n_steps - 1) * p.step_length, abs=1e-12)


def test_footsteps_table_7_1() -> None:
    """For table 7.1, foot_at reproduces eq. 3.1-3.3 (right first, last step by the left foot, equal final x)."""
    check_footsteps(WalkParams())


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(walk_params())
def test_footsteps_random(p: WalkParams) -> None:
    """For random feasible parameters, foot_at reproduces eq. 3.1-3.3 at every plan sample."""
    check_footsteps(p)


def check_timeline(gait: Gait) -> None:
    p = gait.params
    kinds = [ph.kind for ph in gait.phases]
    assert kinds == ["start"] + ["ss", "ds"] * p.n_steps + ["end"]
    for a, b in zip(gait.phases[:-1], gait.phases[1:]):
        assert a.t1 == b.t0
    assert gait.phases[0].t0 == 0.0
    assert gait.duration == pytest.approx(p.duration, abs=1e-12)
    for ph in gait.phases:
        want = {"start": p.start_time, "ss": p.t_ss, "ds": p.t_ds, "end": p.end_time}[ph.kind]
        assert ph.duration == pytest.approx(want, abs=1e-12)
        if ph.kind == "ss":
            k = ph.step_index
            assert ph.t0 == pytest.approx(p.start_time + (k - 1) * p.step_time, abs=1e-12)
            assert ph.support != ph.swing and {ph.support, ph.swing} == {LEFT, RIGHT}


def test_timeline_table_7_1() -> None:
    """Phases are start, (SS_k, DS_k) for k = 1..N, end; contiguous, with durations t_start, t_ss, t_ds, t_end."""
    check_timeline(plan_gait(WalkParams(), ROBOT))


@settings(max_examples=50, deadline=None, derandomize=True, database=None)
@given(walk_params())
def test_timeline_random(p: WalkParams) -> None:
    """The phase timeline holds for random feasible parameters."""
    check_timeline(plan_gait(p, ROBOT))


def test_double_support_rear_and_front() -> None:
    """In DS_k the rear foot is SS_k's support foot and the front one the foot that just landed, l_step ahead."""
    p = WalkParams()
    gait = plan_gait(p, ROBOT)
    for ss, ds in zip(gait.phases[1:-1:2], gait.phases[2:-1:2]):
        assert ds.rear == ss.feet[ss.support]
        assert ds.front == ss.swing_to
        want = 0.0 if ds.last_step else p.step_length
        assert ds.front.x - ds.rear.x == pytest.approx(want, abs=1e-12)
        assert ds.feet[ss.swing] == ss.swing_to
    assert [ph.last_step for ph in gait.phases].count(True) == 2  # SS_N and DS_N


def test_pog_offsets() -> None:
    """POG i (section 3.2) starts at t_offset = t_start + 2 (i - 1) t_s with the single support of the left foot."""
    p = WalkParams()
    gait = plan_gait(p, ROBOT)
    for i in range(1, p.n_steps // 2 + 1):
        t_offset = p.start_time + 2 * (i - 1) * p.step_time
        ph = gait.phase_at(t_offset + 1e-9)
        assert (ph.kind, ph.support, ph.step_index) == ("ss", LEFT, 2 * i - 1)
        ph = gait.phase_at(t_offset + p.step_time + 1e-9)
        assert (ph.kind, ph.support, ph.step_index) == ("ss", RIGHT, 2 * i)


def test_phase_at_half_open() -> None:
    """phase_at uses half-open intervals [t0, t1): a boundary belongs to the later phase, the plan end to the last."""
    gait = plan_gait(WalkParams(), ROBOT)
    for ph in gait.phases[1:]:
        assert gait.phase_at(ph.t0) is ph
    assert gait.phase_at(gait.duration) is gait.phases[-1]
    t = np.linspace(0.0, gait.duration, 997)
    np.testing.assert_array_equal(gait.phase_index(t), [gait.phase_index(float(x)) for x in t])


def test_foot_at_heads_to_landing() -> None:
    """During SS the swing foot's footstep is the one it is heading to (the Heaviside jumps at lift-off)."""
    gait = plan_gait(WalkParams(), ROBOT)
    ss = gait.phases[1]
    assert gait.foot_at(RIGHT, ss.t0 - 1e-9).x == 0.0
    assert gait.foot_at(RIGHT, ss.t0).x == pytest.approx(0.6)
    assert gait.foot_at(LEFT, ss.t0).x == 0.0


def test_narrow_stance_rejected() -> None:
    """step_width below the foot width u is refused with InfeasibleGaitError naming step_width."""
    with pytest.raises(InfeasibleGaitError, match="step_width"):
        plan_gait(WalkParams(step_width=0.1), ROBOT)


def test_time_outside_plan_rejected() -> None:
    """phase_at outside [0, duration] raises PlanningError naming the time."""
    gait = plan_gait(WalkParams(), ROBOT)
    with pytest.raises(PlanningError, match="outside the plan"):
        gait.phase_at(gait.duration + 0.1)
    with pytest.raises(PlanningError, match="outside the plan"):
        gait.phase_index(np.array([-1.0, 0.0]))


def test_sample_times() -> None:
    """sample_times runs from 0 to duration (inclusive) with the sample period."""
    p = WalkParams(sample_time=0.01)
    gait = plan_gait(p, ROBOT)
    t = gait.sample_times()
    assert t[0] == 0.0 and t[-1] == gait.duration
    assert np.allclose(np.diff(t)[:-1], 0.01)
    assert len(t) == int(round(gait.duration / 0.01)) + 1


def test_footstep_geometry() -> None:
    """A footstep's heel/toe edges are at -η l_f / (1 - η) l_f along the foot, its rectangle l_f x u (CCW)."""
    gait = plan_gait(WalkParams(), ROBOT)
    f = gait.footsteps[RIGHT][1]
    assert f.heel_x(ROBOT) == pytest.approx(0.6 - 0.112)
    assert f.toe_x(ROBOT) == pytest.approx(0.6 + 0.112)
    c = f.corners(ROBOT)
    area = 0.5 * np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])
    assert area == pytest.approx(ROBOT.foot_length * ROBOT.foot_width)
    assert math.isclose(c[:, 1].max(), -0.115 + 0.0735) and math.isclose(c[:, 1].min(), -0.115 - 0.0735)
