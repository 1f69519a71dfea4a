"""The push map's pure logic (issue #15, heeltoe_walk.push_map): cells, push times from the plan's
timing, forces, the bisection against a simulated survival threshold, the classification of a
walk.py run, key naming and aggregation."""

from __future__ import annotations

import math

import pytest

from heeltoe_model.footstep import RIGHT
from heeltoe_model.robot import load_robot
from heeltoe_model.walk_params import WalkParams
from heeltoe_planner.gait import plan_gait
from heeltoe_walk import push_map as pm


@pytest.fixture(scope="module")
def gait():
    return plan_gait(WalkParams(n_steps=4), load_robot())


def test_cells_are_8_directions_by_4_instants_plus_8_standing():
    """The full map has 32 walking cells (every 45°, 4 instants) and 8 standing ones; --quick 4 x mid SS."""
    full = pm.cells()
    assert len(full) == 40 and len(set(full)) == 40
    assert sorted({c.direction_deg for c in full}) == list(range(0, 360, 45))
    assert sum(c.mode == pm.STAND for c in full) == 8
    quick = pm.cells(quick=True)
    assert [(c.instant, c.direction_deg) for c in quick] == [("ss50", 0), ("ss50", 90), ("ss50", 180), ("ss50", 270)]
    assert pm.cells(only=pm.STAND) == [c for c in full if c.mode == pm.STAND]
    assert pm.cells(only=pm.WALK) == [c for c in full if c.mode == pm.WALK]
    with pytest.raises(pm.PushMapError, match="only"):
        pm.cells(only="run")


def test_push_times_of_table_7_1_step_2(gait):
    """start_delay 3.0 s + t_start 0.7 s + t_s 1.0 s + f t_ss (t_ss 0.9 s), and the middle of DS_2."""
    assert pm.push_time(gait, "ss25", 3.0) == pytest.approx(4.925, abs=1e-9)
    assert pm.push_time(gait, "ss50", 3.0) == pytest.approx(5.15, abs=1e-9)
    assert pm.push_time(gait, "ss75", 3.0) == pytest.approx(5.375, abs=1e-9)
    assert pm.push_time(gait, "ds", 3.0) == pytest.approx(3.0 + 0.7 + 1.0 + 0.9 + 0.05, abs=1e-9)
    # in SS_2 the right foot is the stance foot (right foot first, eq. 3.2)
    assert gait.phase_at(pm.push_time(gait, "ss50", 0.0)).support == RIGHT


def test_push_times_follow_the_plan_timing_and_the_grid():
    """Other timing: t_s 0.8 s, DSR 0.2, t_start 0.5 s (t_ss 0.64 s, t_ds 0.16 s); rounded to 1 ms."""
    g = plan_gait(WalkParams(n_steps=4, step_time=0.8, double_support_ratio=0.2, start_time=0.5), load_robot())
    assert pm.push_time(g, "ss25", 3.0) == pytest.approx(3.0 + 0.5 + 0.8 + 0.16, abs=1e-9)
    assert pm.push_time(g, "ds", 3.0) == pytest.approx(3.0 + 0.5 + 0.8 + 0.64 + 0.08, abs=1e-9)
    assert pm.push_time(g, "ss50", 3.0001) == pytest.approx(3.0 + 0.5 + 0.8 + 0.32, abs=1e-9)
    assert pm.push_time(g, "ss75", 0.0, step=3) == pytest.approx(0.5 + 1.6 + 0.48, abs=1e-9)


def test_bad_instants_steps_and_cells_are_refused(gait):
    """Unknown instants, steps outside the plan, malformed cells: PushMapError naming the value."""
    with pytest.raises(pm.PushMapError, match="ss60"):
        pm.push_time(gait, "ss60", 3.0)
    with pytest.raises(pm.PushMapError, match="step = 5"):
        pm.push_time(gait, "ss50", 3.0, step=5)
    with pytest.raises(pm.PushMapError, match="360"):
        pm.Cell(pm.WALK, 360, "ss50")
    with pytest.raises(pm.PushMapError, match="instant"):
        pm.Cell(pm.WALK, 0, None)
    with pytest.raises(pm.PushMapError, match="no gait instant"):
        pm.Cell(pm.STAND, 0, "ds")


def test_push_force_is_impulse_over_duration_along_the_direction():
    """F = J / T (cos a, sin a): 25 N s over 0.1 s at 0° is 250 N forward, at 90° 250 N left, exact zeros."""
    assert pm.push_force(25.0, 0, 0.1) == (pytest.approx(250.0), 0.0)
    assert pm.push_force(25.0, 90, 0.1) == (0.0, pytest.approx(250.0))
    assert pm.push_force(25.0, 270, 0.1) == (0.0, pytest.approx(-250.0))
    fx, fy = pm.push_force(10.0, 135, 0.1)
    assert (fx, fy) == (pytest.approx(-100 / math.sqrt(2)), pytest.approx(100 / math.sqrt(2)))
    assert math.hypot(fx, fy) * 0.1 == pytest.approx(10.0)
    with pytest.raises(pm.PushMapError, match="impulse"):
        pm.push_force(-1.0, 0, 0.1)
    with pytest.raises(pm.PushMapError, match="duration"):
        pm.push_force(1.0, 0, 0.0)


def _bisect(threshold: float, **kw):
    """Run a Bisection against a robot that survives exactly J <= threshold."""
    b = pm.Bisection(**kw)
    n = 0
    while (j := b.next()) is not None:
        b.record(j, j <= threshold)
        n += 1
        assert n < 100
    return b, n


@pytest.mark.parametrize("threshold", [0.3, 5.0, 18.75, 19.9, 32.5, 38.74, 38.9, 39.9])
def test_bisection_brackets_the_threshold_to_the_resolution_in_5_walks(threshold):
    """Below the 40 N s bracket: 5 trials (6 in its top 1.25 N s, where 40 itself is tried),
    lo <= threshold < fell, fell - lo <= 1.25 N s."""
    b, n = _bisect(threshold, hi=40.0)
    assert n == (5 if threshold < 38.75 else 6)
    assert b.lo <= threshold < b.fell
    assert b.fell - b.lo <= 1.25 + 1e-9
    assert not b.unbounded and b.done


@pytest.mark.parametrize("threshold", [40.0, 52.0, 79.0])
def test_bisection_doubles_the_bracket_when_its_top_is_survived(threshold):
    """At or above the bracket top: hi is tested, the bracket doubles, the result is still exact to 1.25 N s."""
    b, n = _bisect(threshold, hi=40.0)
    assert b.lo <= threshold < b.fell
    assert b.fell - b.lo <= 1.25 + 1e-9
    assert 40.0 in [j for j, _ in b.trials]
    assert n <= 2 * (5 + 1)  # [0, 40] and 40, then [40, 80] and 80


def test_bisection_stops_at_the_cap_and_says_unbounded():
    """No fall up to the cap: lo = cap, unbounded, no further trial."""
    b, _ = _bisect(1e6, hi=40.0, cap=80.0)
    assert b.lo == 80.0 and b.fell is None and b.unbounded and b.next() is None


def test_bisection_with_a_fall_everywhere_ends_at_lo():
    """Falls at every impulse: lo stays the given survived impulse (0), fell is the first grid point."""
    b, n = _bisect(-1.0, hi=40.0)
    assert b.lo == 0.0 and b.fell == 1.25 and n == 5


@pytest.mark.parametrize("guess", [20.0, 20.4, 1.0, 35.0, 60.0])
@pytest.mark.parametrize("threshold", [-1.0, 0.3, 19.9, 20.0, 21.3, 33.0, 70.0])
def test_search_from_a_guess_finds_the_same_limit(guess, threshold):
    """From any guess the search brackets the limit to 1.25 N s like the plain bisection does."""
    b, n = _bisect(threshold, hi=40.0, guess=guess)
    plain, _ = _bisect(threshold, hi=40.0)
    assert b.fell is not None and b.fell - b.lo <= 1.25 + 1e-9 and b.lo <= max(threshold, 0.0) < b.fell
    assert b.lo == pytest.approx(plain.lo) and b.fell == pytest.approx(plain.fell)
    assert n <= 2 + 2 * math.ceil(math.log2(2 + abs(threshold - guess) / 1.25)) + 1


def test_a_right_guess_costs_two_walks():
    """The guess survived and guess + 1.25 N s fell: done after those two."""
    b, n = _bisect(25.6, hi=40.0, guess=25.0)
    assert n == 2 and (b.lo, b.fell) == (25.0, 26.25)
    b, n = _bisect(24.9, hi=40.0, guess=25.0)
    assert n == 2 and (b.lo, b.fell) == (23.75, 25.0)


def test_bisection_refuses_a_result_for_another_impulse_and_bad_brackets():
    """record() must answer the pending trial; brackets must be finite and ordered."""
    b = pm.Bisection(hi=40.0)
    assert b.next() == 20.0
    assert b.next() == 20.0  # asking again does not advance
    with pytest.raises(pm.PushMapError, match="pending"):
        b.record(10.0, True)
    with pytest.raises(pm.PushMapError, match="hi"):
        pm.Bisection(hi=0.0)
    with pytest.raises(pm.PushMapError, match="resolution"):
        pm.Bisection(hi=40.0, resolution=0.0)
    with pytest.raises(pm.PushMapError, match="cap"):
        pm.Bisection(hi=40.0, cap=20.0)


def test_classify_reads_walk_py_outcomes():
    """Exit 0: survived; 'fell at t = X' at/after the push: fell; before it or not tick-exact or
    anything else failing: invalid; a standing trial's fall in the walk after its window: survived."""
    fell = "walk FAILED: fell at t = 2.61 s into the walk (trunk tilt 16.0 deg > 15.0 deg)"
    assert pm.classify(True, "walk succeeded: walked 4 steps", 5.15, 3.0).result == pm.SURVIVED
    assert pm.classify(False, fell, 5.15, 3.0).result == pm.FELL
    assert pm.classify(False, fell, 5.7, 3.0).result == pm.INVALID  # fell at 5.61 s, before the push
    assert pm.classify(True, "walk succeeded", 5.15, 3.0, exact=False).result == pm.INVALID
    assert pm.classify(False, "walk FAILED: node sim_node died (exit code 1): x", 5.15, 3.0).result == pm.INVALID
    assert pm.classify(False, fell, None, 3.0).result == pm.FELL  # the unpushed walk fell
    # standing: pushed at 3.0 s, walk starts at 6.0 s; walk.py's time is relative to the walk start
    stand_fall = "walk FAILED: fell at t = -1.80 s into the walk (trunk tilt 15.2 deg > 15.0 deg)"
    assert pm.classify(False, stand_fall, 3.0, 6.0, watch_until=6.0).result == pm.FELL
    late = pm.classify(False, "walk FAILED: fell at t = 0.90 s into the walk (x)", 3.0, 6.0, watch_until=6.0)
    assert late.result == pm.SURVIVED and late.fell_after_watch


def test_keys_and_aggregation():
    """Per cell J and J / M; walk min / median over walking cells, stand min over standing ones;
    the first configuration unprefixed, the others under their name, quick under push.quick."""
    cells = {pm.Cell(pm.WALK, 0, "ss50"): 20.0, pm.Cell(pm.WALK, 90, "ss50"): 25.0,
             pm.Cell(pm.WALK, 180, "ds"): 32.5, pm.Cell(pm.STAND, 0): 45.0, pm.Cell(pm.STAND, 90): 40.0}
    out = pm.aggregate("push", cells, 80.0)
    assert out["push.walk.ss50.dir000_Ns"] == 20.0
    assert out["push.walk.ss50.dir000_mps"] == 0.25
    assert out["push.walk.ds.dir180_Ns"] == 32.5
    assert out["push.stand.dir090_mps"] == 0.5
    assert out["push.walk_min_Ns"] == 20.0 and out["push.walk_median_Ns"] == 25.0
    assert out["push.stand_min_Ns"] == 40.0 and out["push.stand_min_mps"] == 0.5
    assert pm.config_prefix("default", primary=True) == "push"
    assert pm.config_prefix("step_adjustment_off", primary=False) == "push.step_adjustment_off"
    assert pm.config_prefix("default", primary=True, quick=True) == "push.quick"
    assert "push.stand_min_Ns" not in pm.aggregate("push", {pm.Cell(pm.WALK, 0, "ds"): 1.0}, 80.0)
    with pytest.raises(pm.PushMapError, match="mass"):
        pm.aggregate("push", cells, 0.0)
    with pytest.raises(pm.PushMapError, match="configuration name"):
        pm.config_prefix("bad.name", primary=False)


def test_table_and_polar_series():
    """The table has a row per measured instant and 'stand', entries 'J (J/M)'; the polar series are closed."""
    res = {pm.Cell(pm.WALK, d, "ss50"): 10.0 + d / 45 for d in (0, 90, 180, 270)}
    res[pm.Cell(pm.STAND, 0)] = 40.0
    text = pm.table_markdown({"default": res}, 80.0, {"default": {pm.Cell(pm.STAND, 0): True}})
    assert "| ss50 | 10.00 (0.12) | 12.00 (0.15) | 14.00 (0.17) | 16.00 (0.20) |" in text
    assert "| stand | >=40.00 (0.50) | - | - | - |" in text
    series = pm.polar_series(res, ["ss50", None])
    ang, val = series["ss50"]
    assert len(ang) == 5 and ang[0] == ang[-1] == 0.0 and val == [10.0, 12.0, 14.0, 16.0, 10.0]
    assert series["stand"][1] == [40.0, 40.0]
