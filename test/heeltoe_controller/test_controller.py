"""Controller core: config, reference, state machine, closed loop with the ideal three-mass world."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from heeltoe_controller.controller import PreviewController
from heeltoe_controller.controller_config import ControllerConfig, ControllerConfigError, ControllerError
from heeltoe_controller.ideal_model import IdealThreeMassWorld
from heeltoe_controller.preview_control import gain_synthesis, output_row
from heeltoe_controller.reference import ReferenceTrajectory, ReferenceTrajectoryError, synthetic_walk
from heeltoe_model.robot import stand_pose
from heeltoe_walk.ideal_episode import run_ideal_episode

DT = 0.005


# ---- fixtures ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def kin(robot):
    from heeltoe_model.kinematics import RobotKinematics

    return RobotKinematics(robot)


def _stand_reference(robot, kin, duration=4.0, height=0.55):
    t = np.arange(int(round(duration / DT)) + 1) * DT
    n = t.size
    q = np.tile(stand_pose(robot, height), (n, 1))
    return ReferenceTrajectory(
        robot, t, q, np.zeros_like(q), np.zeros((n, 2)), np.tile([0.0, 0.0, height], (n, 1)),
        np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), kin,
    )


@pytest.fixture(scope="module")
def stand_ref(robot, kin):
    return _stand_reference(robot, kin)


@pytest.fixture(scope="module")
def walk_ref(robot, kin):
    return synthetic_walk(robot, kinematics=kin)


@pytest.fixture(scope="module")
def table71_ref(robot, kin):
    """The planner's table 7.1 plan, or None (reason) if it cannot plan it (yet)."""
    from heeltoe_model.walk_params import PlanningError, WalkParams

    try:
        from heeltoe_planner.plan import make_plan

        plan = make_plan(WalkParams(), robot, whole_body=False, kinematics=kin)
    except (ImportError, PlanningError) as err:
        return str(err)
    return ReferenceTrajectory.from_plan(plan, robot, kin)


def _cfg(**kw) -> ControllerConfig:
    # the ideal world's sensor delay; its true ZMP is the three-mass one (eq. 2.3), so that is the
    # model of the plan's own ZMP here (the default, whole_body, is for the URDF world)
    kw.setdefault("plan_zmp_model", "three_mass")
    kw.setdefault("zmp_delay_ticks", 1)
    return ControllerConfig(**kw)


# ---- config ----------------------------------------------------------------------------------------
def test_config_defaults_are_the_contract_values():
    """ControllerConfig() has the contract's defaults (rate 200 Hz, preview 1.6 s, ...)."""
    c = ControllerConfig()
    assert (c.rate_hz, c.preview_time, c.zmp_weight, c.jerk_weight) == (200.0, 1.6, 1.0, 1e-6)
    assert (c.zmp_feedback, c.contact_force_threshold, c.sensor_timeout, c.trunk_state_source) == (
        True, 20.0, 0.05, "odom")
    assert c.preview_steps == 320 and c.dt == pytest.approx(0.005)


@pytest.mark.parametrize(
    "kw, words",
    [
        (dict(preview_time=0.004), ("preview_time", "one control tick")),
        (dict(rate_hz=5.0), ("rate_hz", "[10.0, 2000.0]")),
        (dict(rate_hz=float("nan")), ("rate_hz",)),
        (dict(sensor_timeout=0.001), ("sensor_timeout", "one control tick")),
        (dict(jerk_weight=0.0), ("jerk_weight",)),
        (dict(trunk_state_source="gps"), ("trunk_state_source", "odom")),
        (dict(zmp_feedback=1), ("zmp_feedback",)),
        (dict(zmp_delay_ticks=99), ("zmp_delay_ticks", "20")),
    ],
)
def test_bad_config_is_refused_naming_the_value_and_the_limit(kw, words):
    """Each invalid parameter raises ControllerConfigError whose text names it and its limit."""
    with pytest.raises(ControllerConfigError) as err:
        ControllerConfig(**kw)
    for w in words:
        assert w in str(err.value)


# ---- reference ------------------------------------------------------------------------------------
def test_reference_sole_poses_are_trunk_pose_composed_with_leg_fk(robot, kin, walk_ref):
    """Grid sole poses equal T_odom_trunk ∘ leg_fk(q) at the plan samples, feet start at ±w/2 on
    the ground, and the support foot is never the swinging one."""
    g = walk_ref.grid(DT)
    for k in (0, 500, 1234, g.n_plan - 1):
        for i, side in enumerate(("l_", "r_")):
            R, p = kin.leg_fk(side, walk_ref.q[k, 6 * i : 6 * i + 6])
            assert np.allclose(g.sole_p[k, i], walk_ref.trunk_pos[k] + p, atol=1e-12)
            assert np.allclose(g.sole_R[k, i], R, atol=1e-12)
    assert np.allclose(g.sole_p[0, :, 1], [0.115, -0.115], atol=1e-9)
    assert np.allclose(g.sole_p[0, :, 2], 0.0, atol=1e-9)
    assert np.all(g.contact[np.arange(g.size), g.support])
    assert np.any(~g.contact[:, 1]) and np.any(~g.contact[:, 0])  # both feet swing sometime


def test_reference_interpolates_and_holds_outside(walk_ref):
    """Between samples the joints follow the Hermite cubic (matching q and dq at the samples);
    before t_0 and after the end the first/last sample is held at rest."""
    a = walk_ref.at(1.5)
    assert np.allclose(a.q, walk_ref.q[300], atol=1e-12)
    mid = walk_ref.at(1.5025)
    assert np.all(np.abs(mid.q - 0.5 * (walk_ref.q[300] + walk_ref.q[301])) < 1e-4)
    before, after = walk_ref.at(-3.0), walk_ref.at(walk_ref.t_end + 5.0)
    assert np.allclose(before.q, walk_ref.q[0]) and np.allclose(before.dq, 0.0)
    assert np.allclose(after.q, walk_ref.q[-1]) and np.allclose(after.dq, 0.0)
    assert np.allclose(after.trunk_vel, 0.0) and np.allclose(after.trunk_acc, 0.0)


def test_reference_grid_at_another_rate_matches_the_plan_at_common_times(walk_ref):
    """A 400 Hz grid agrees with the 200 Hz plan samples at every other tick."""
    g = walk_ref.grid(DT / 2)
    assert np.allclose(g.q[::2][: walk_ref.t.size], walk_ref.q, atol=1e-12)
    assert np.allclose(g.trunk_pos[::2][: walk_ref.t.size], walk_ref.trunk_pos, atol=1e-12)


def test_synthetic_walk_is_consistent_with_the_three_mass_model(walk_ref):
    """The synthetic plan's three-mass ZMP (eq. 2.3-2.4) tracks its reference ZMP (RMS < 2 mm)."""
    g = walk_ref.grid(DT)
    e = g.zmp_model - g.zmp
    assert np.all(np.sqrt(np.mean(e * e, axis=0)) < 2e-3)


@pytest.mark.parametrize(
    "field, bad, word",
    [("q", np.nan, "q"), ("t", None, "strictly increasing"), ("zmp", "shape", "zmp")],
)
def test_reference_refuses_malformed_arrays(robot, kin, field, bad, word):
    """NaN joints, non-increasing time and mis-shaped arrays raise ReferenceTrajectoryError."""
    t = np.arange(5) * DT
    args = dict(
        t=t, q=np.zeros((5, 12)), dq=np.zeros((5, 12)), zmp=np.zeros((5, 2)),
        trunk_pos=np.tile([0, 0, 0.55], (5, 1)), trunk_quat=np.tile([0, 0, 0, 1.0], (5, 1)),
    )
    if field == "q":
        args["q"][2, 3] = np.nan
    elif field == "t":
        args["t"] = np.array([0.0, 0.01, 0.01, 0.02, 0.03])
    else:
        args["zmp"] = np.zeros((4, 2))
    with pytest.raises(ReferenceTrajectoryError, match=word):
        ReferenceTrajectory(robot, kinematics=kin, **args)


# ---- states ----------------------------------------------------------------------------------------
def test_idle_holds_the_first_sample_or_the_stand_pose(robot, kin, walk_ref):
    """Before start the command is the reference's first sample at rest; without a reference
    it is stand_pose(robot, 0.55)."""
    world = IdealThreeMassWorld(robot, walk_ref, DT)
    obs = world.reset()
    c = PreviewController(robot, walk_ref, _cfg(), kin)
    out = c.update(obs, 0.0)
    assert out.state == "IDLE" and np.allclose(out.command.position, walk_ref.q[0])
    assert np.allclose(out.command.velocity, 0.0)
    bare = PreviewController(robot, None, _cfg(), kin)
    out = bare.update(obs, 0.0)
    assert np.allclose(out.command.position, stand_pose(robot, 0.55))
    with pytest.raises(ControllerError, match="no reference"):
        bare.start(0.0)


def test_uncorrected_commands_are_the_plan_one_tick_ahead(robot, kin, walk_ref):
    """With the correction held at zero (feed-forward only, reference made model-consistent) the
    command answering tick k is the plan's q[k+1], dq[k+1] (IK of FK round trip)."""
    g = walk_ref.grid(DT)
    consistent = ReferenceTrajectory(
        robot, walk_ref.t, walk_ref.q, walk_ref.dq, g.zmp_model[: walk_ref.t.size], walk_ref.trunk_pos,
        walk_ref.trunk_quat, kin,
    )
    c = PreviewController(robot, consistent, _cfg(zmp_feedback=False), kin)
    world = IdealThreeMassWorld(robot, consistent, DT)
    obs = world.reset()
    c.start(0.0)
    for k in range(800):
        out = c.update(obs, obs.t)
        assert np.allclose(out.command.position, consistent.q[k + 1], atol=1e-9)
        obs = world.step(out.command)
    assert np.max(np.abs(c.law.X)) < 1e-6


def test_walk_ends_in_done_holding_the_final_pose(robot, kin, stand_ref):
    """After the last sample the state is DONE, the command is the final pose at rest and stays."""
    c = PreviewController(robot, stand_ref, _cfg(), kin)
    log = run_ideal_episode(c, IdealThreeMassWorld(robot, stand_ref, DT), settle=0.2)
    assert log.states[-1] == "DONE"
    world = IdealThreeMassWorld(robot, stand_ref, DT)
    obs = world.reset()
    o1 = c.update(obs, 100.0)
    o2 = c.update(obs, 101.0)
    assert o1.state == o2.state == "DONE"
    assert np.allclose(o1.command.position, stand_ref.q[-1], atol=1e-6)
    assert np.array_equal(o1.command.position, o2.command.position) and np.allclose(o2.command.velocity, 0.0)


def test_a_new_reference_is_refused_while_walking_and_taken_when_done(robot, kin, stand_ref):
    """set_reference raises while WALKING; after DONE it is taken and the state is IDLE."""
    c = PreviewController(robot, stand_ref, _cfg(), kin)
    world = IdealThreeMassWorld(robot, stand_ref, DT)
    obs = world.reset()
    c.start(0.0)
    c.update(obs, 0.0)
    other = _stand_reference(robot, kin, duration=1.0)
    with pytest.raises(ControllerError, match="WALKING"):
        c.set_reference(other)
    assert c.reference is stand_ref
    c.update(obs, 10.0)  # past the end
    assert c.state == "DONE"
    c.set_reference(other)
    assert c.reference is other and c.state == "IDLE"


def test_nan_in_an_observation_keeps_the_last_safe_command(robot, kin, walk_ref):
    """A NaN wrench or joint never reaches the command: the last safe command is returned."""
    c = PreviewController(robot, walk_ref, _cfg(), kin)
    world = IdealThreeMassWorld(robot, walk_ref, DT)
    obs = world.reset()
    c.start(0.0)
    for _ in range(50):
        out = c.update(obs, obs.t)
        obs = world.step(out.command)
    good = out.command.position.copy()
    bad_w = replace(obs, wrench_l=replace(obs.wrench_l, torque=np.array([np.nan, 0.0, 0.0])))
    held = c.update(bad_w, obs.t)
    assert np.array_equal(held.command.position, good) and np.all(np.isfinite(held.command.velocity))
    q = obs.q.copy()
    q[4] = np.inf
    held = c.update(replace(obs, q=q), obs.t)
    assert np.array_equal(held.command.position, good)
    assert c.stats.invalid_observations == 2 and "q" in held.note


@pytest.mark.parametrize("tilt_deg, height, why", [(20.0, 0.55, "tilt"), (0.0, 0.35, "height")])
def test_tilt_or_low_trunk_latches_fallen(robot, kin, walk_ref, tilt_deg, height, why):
    """A trunk tilted beyond 15° or lower than 0.4 m makes the controller FALLEN: it holds."""
    c = PreviewController(robot, walk_ref, _cfg(), kin)
    world = IdealThreeMassWorld(robot, walk_ref, DT)
    obs = world.reset()
    c.start(0.0)
    out = c.update(obs, 0.0)
    a = math.radians(tilt_deg)
    quat = np.array([math.sin(a / 2), 0.0, 0.0, math.cos(a / 2)])
    fallen = replace(obs, base_orientation=quat, imu_orientation=quat, base_position=np.array([0, 0, height]))
    o = c.update(fallen, DT)
    assert c.state == "FALLEN" and why in o.note
    assert np.array_equal(o.command.position, out.command.position)
    assert c.update(obs, 2 * DT).state == "FALLEN"  # latched


def test_fault_holds_and_the_walk_resumes_where_it_paused(robot, kin, walk_ref):
    """In FAULT the last safe command is held; after clear_fault the plan continues from the
    tick it paused at (the fault's duration is not skipped)."""
    c = PreviewController(robot, walk_ref, _cfg(), kin)
    world = IdealThreeMassWorld(robot, walk_ref, DT)
    obs = world.reset()
    c.start(0.0)
    for _ in range(100):
        out = c.update(obs, obs.t)
        obs = world.step(out.command)
    c.set_fault("stale sensors", obs.t)
    held = c.update(obs, obs.t + 0.5)
    assert held.state == "FAULT" and np.array_equal(held.command.position, out.command.position)
    c.clear_fault(obs.t + 1.0)
    nxt = c.update(obs, obs.t + 1.0)
    assert nxt.state == "WALKING" and nxt.tick == 100


def _walk_ticks(c, world, obs, n):
    """``n`` closed-loop ticks from ``obs``; (last output, next observation)."""
    out = None
    for _ in range(n):
        out = c.update(obs, obs.t)
        obs = world.step(out.command)
    return out, obs


@pytest.mark.parametrize("detected_after, paused", [(0.05, 0.1), (0.3, 2.0)])
def test_a_walk_paused_by_a_fault_resumes_at_the_tick_after_the_last_answered(robot, kin, walk_ref,
                                                                              detected_after, paused):
    """Whenever the FAULT is detected (``detected_after`` the last answered tick, as the node
    does after ``sensor_timeout``) and however long it lasts, the first tick after clear_fault
    answers plan tick k_prev + 1, and from there every command equals, bit for bit, that of an
    undisturbed controller fed the same observations (no jump, nothing skipped)."""
    ref_c = PreviewController(robot, walk_ref, _cfg(), kin)
    c = PreviewController(robot, walk_ref, _cfg(), kin)
    world = IdealThreeMassWorld(robot, walk_ref, DT)
    obs = world.reset()
    ref_c.start(0.0)
    c.start(0.0)
    for _ in range(80):
        out = c.update(obs, obs.t)
        assert np.array_equal(ref_c.update(obs, obs.t).command.position, out.command.position)
        obs = world.step(out.command)
    t_last = obs.t - DT  # the last answered tick (79)
    c.set_fault("stale sensors", t_last + detected_after)
    held = c.update(obs, t_last + detected_after + DT)
    assert held.state == "FAULT" and np.array_equal(held.command.position, out.command.position)
    t_resume = t_last + detected_after + paused
    c.clear_fault(t_resume)
    for j in range(20):  # the same observations, c's clock shifted by the pause
        mine = c.update(obs, t_resume + j * DT)
        theirs = ref_c.update(obs, obs.t)
        assert mine.state == theirs.state == "WALKING" and mine.tick == theirs.tick == 80 + j
        assert np.array_equal(mine.command.position, theirs.command.position)
        assert np.array_equal(mine.command.velocity, theirs.command.velocity)
        obs = world.step(theirs.command)
    assert c.stats.missed_ticks == 0


def test_a_new_reference_is_refused_while_a_walk_is_paused_by_a_fault(robot, kin, walk_ref):
    """FAULT mid-walk: set_reference raises naming the paused walk; the plan, the held command
    and, after clear_fault, the walk's next plan tick are unchanged; after DONE it is taken."""
    c = PreviewController(robot, walk_ref, _cfg(), kin)
    world = IdealThreeMassWorld(robot, walk_ref, DT)
    obs = world.reset()
    c.start(0.0)
    out, obs = _walk_ticks(c, world, obs, 50)
    c.set_fault("stale sensors", obs.t + 0.05)
    assert c.reference_refusal() == "while FAULT (walk paused)"
    other = _stand_reference(robot, kin, duration=1.0)
    with pytest.raises(ControllerError, match="FAULT"):
        c.set_reference(other)
    with pytest.raises(ControllerError, match="FAULT"):
        c.apply(c.prepare(c.config, other))
    assert c.reference is walk_ref and c.state == "FAULT"
    assert np.array_equal(c.held_command().position, out.command.position)
    c.clear_fault(obs.t + 1.0)
    assert c.update(obs, obs.t + 1.0).tick == 50
    c.update(obs, 1e3)  # past the end
    assert c.state == "DONE" and c.reference_refusal() is None
    c.set_reference(other)
    assert c.reference is other and c.state == "IDLE"


@pytest.mark.parametrize("before", ["IDLE", "DONE"])
def test_a_fault_outside_a_walk_defers_a_new_reference_too(robot, kin, stand_ref, before):
    """FAULT from IDLE or DONE holds the last safe command: a new reference is refused (the held
    command would become the new plan's first sample) until the fault clears."""
    c = PreviewController(robot, stand_ref, _cfg(), kin)
    obs = IdealThreeMassWorld(robot, stand_ref, DT).reset()
    if before == "DONE":
        c.start(0.0)
    c.update(obs, 0.0)
    c.update(obs, 1e3)
    assert c.state == before
    held = c.held_command().position.copy()
    c.set_fault("stale sensors", 1e3)
    assert c.reference_refusal() == "while FAULT"
    other = _stand_reference(robot, kin, duration=1.0, height=0.5)
    with pytest.raises(ControllerError, match="FAULT"):
        c.set_reference(other)
    assert c.reference is stand_ref and np.array_equal(c.held_command().position, held)
    c.clear_fault(1e3 + 1.0)
    assert c.state == before and c.reference_refusal() is None
    c.set_reference(other)
    assert c.reference is other and c.state == "IDLE"


def test_a_new_reference_is_refused_while_fallen_and_taken_after_a_reset(robot, kin, walk_ref):
    """FALLEN: set_reference raises naming FALLEN, the held command (the last safe one at rest)
    does not change; after reset() (the new episode) the reference is taken."""
    c = PreviewController(robot, walk_ref, _cfg(), kin)
    world = IdealThreeMassWorld(robot, walk_ref, DT)
    obs = world.reset()
    c.start(0.0)
    out, obs = _walk_ticks(c, world, obs, 30)
    quat = np.array([0.0, math.sin(math.radians(10.0)), 0.0, math.cos(math.radians(10.0))])  # 20° pitch
    held = c.update(replace(obs, base_orientation=quat, imu_orientation=quat), obs.t)
    assert c.state == "FALLEN" and c.reference_refusal() == "while FALLEN"
    other = _stand_reference(robot, kin, duration=1.0)
    with pytest.raises(ControllerError, match="FALLEN"):
        c.set_reference(other)
    again = c.update(obs, obs.t + DT)
    assert c.reference is walk_ref and again.state == "FALLEN"
    assert np.array_equal(again.command.position, out.command.position)
    assert np.array_equal(again.command.position, held.command.position) and not np.any(again.command.velocity)
    c.reset()
    assert c.state == "IDLE" and c.reference_refusal() is None
    c.set_reference(other)
    assert c.reference is other


def test_missed_ticks_are_counted_and_caught_up(robot, kin, walk_ref):
    """An update 3 ticks after the previous one counts 2 missed ticks."""
    c = PreviewController(robot, walk_ref, _cfg(), kin)
    obs = IdealThreeMassWorld(robot, walk_ref, DT).reset()
    c.start(0.0)
    c.update(obs, 0.0)
    c.update(obs, DT)
    out = c.update(obs, 4 * DT)
    assert out.tick == 4 and c.stats.missed_ticks == 2


def test_kinematic_trunk_estimate_equals_ground_truth_in_the_ideal_world(robot, kin, walk_ref):
    """trunk_state_source='kinematics' (planned support foot + leg FK + IMU) reproduces the
    ground-truth base position when the support foot is where it was planned."""
    c = PreviewController(robot, walk_ref, _cfg(trunk_state_source="kinematics"), kin)
    world = IdealThreeMassWorld(robot, walk_ref, DT)
    obs = world.reset()
    c.start(0.0)
    for _ in range(700):
        out = c.update(obs, obs.t)
        assert np.allclose(out.trunk_position_estimate, obs.base_position, atol=1e-9)
        obs = world.step(out.command)


def test_undefined_zmp_falls_back_to_the_model_error(robot, kin, stand_ref):
    """With both feet unloaded the measured ZMP is None, counted, and the command stays finite."""
    c = PreviewController(robot, stand_ref, _cfg(), kin)
    world = IdealThreeMassWorld(robot, stand_ref, DT)
    obs = world.reset()
    c.start(0.0)
    zero = replace(obs.wrench_l, force=np.zeros(3), torque=np.zeros(3))
    out = c.update(replace(obs, wrench_l=zero, wrench_r=zero), 0.0)
    assert out.zmp_measured is None and out.zmp_error is None and c.stats.zmp_undefined == 1
    assert np.all(np.isfinite(out.command.position))


# ---- gains ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "change",
    [dict(preview_time=0.8), dict(zmp_weight=5.0), dict(jerk_weight=1e-7), dict(rate_hz=400.0)],
)
def test_recomputed_gains_equal_a_fresh_dare_solution(robot, kin, walk_ref, change):
    """After reconfigure(), K and G equal gain_synthesis(...) of the new parameters."""
    c = PreviewController(robot, walk_ref, _cfg(), kin)
    new = c.config.with_changes(**change)
    c.reconfigure(new)
    fresh = gain_synthesis(new.dt, new.preview_steps, output_row(robot, walk_ref.trunk_height),
                           new.zmp_weight, new.jerk_weight)
    assert np.allclose(c.gains.K, fresh.K, rtol=1e-12) and np.allclose(c.gains.G, fresh.G, rtol=1e-12)
    assert c.gains.preview_steps == new.preview_steps


def test_a_reference_with_another_trunk_height_recomputes_the_gains(robot, kin):
    """Taking a plan with h = 0.60 m gives the gains of D(h = 0.60)."""
    c = PreviewController(robot, _stand_reference(robot, kin, 1.0, 0.55), _cfg(), kin)
    c.set_reference(_stand_reference(robot, kin, 1.0, 0.60))
    fresh = gain_synthesis(DT, 320, output_row(robot, 0.60), 1.0, 1e-6)
    assert c.prepared.trunk_height == pytest.approx(0.60, abs=1e-12)
    assert np.allclose(c.gains.K, fresh.K, rtol=1e-9)  # h is a mean of 201 samples: rounding


def test_changing_the_rate_mid_walk_is_bumpless(robot, kin, walk_ref):
    """Switching 200 -> 400 Hz mid-walk keeps walking at the same plan time (no tick counted as
    missed), and consecutive commanded joints differ by no more than the plan's own motion."""
    c = PreviewController(robot, walk_ref, _cfg(), kin)
    world = IdealThreeMassWorld(robot, walk_ref, DT)
    obs = world.reset()
    c.start(0.0)
    for _ in range(600):
        out = c.update(obs, obs.t)
        obs = world.step(out.command)
    c.reconfigure(c.config.with_changes(rate_hz=400.0))
    prev = out.command.position
    t = obs.t - DT  # the last update's time (tick 599 at 200 Hz = tick 1198 at 400 Hz)
    for _j in range(40):
        t += 0.0025
        nxt = c.update(obs, t)
        assert nxt.state == "WALKING"
        assert np.max(np.abs(nxt.command.position - prev)) < 0.05
        prev = nxt.command.position
    assert c.stats.missed_ticks == 0 and nxt.tick == 2 * 599 + 40


# ---- closed loop with the ideal world -------------------------------------------------------------
PLANT_ERROR = (0.02, -0.015, 0.0)  # [m] the ideal world's true trunk COM off base_link: a plant the controller does not know


def _broken(c: PreviewController, how: str) -> PreviewController:
    """The same controller with deliberately wrong gains (the tests below must tell it apart)."""
    g = c.gains
    if how == "zero":
        wrong = replace(g, K_s=0.0, K_x=np.zeros(3), G=np.zeros_like(g.G))
    else:  # "no_integral": preview and state feedback only, as without the error integral
        wrong = replace(g, K_s=0.0)
    c.apply(replace(c.prepared, gains=wrong))  # the law's gains, kept through start()
    return c


def _tracking(robot, kin, ref, world_kw, broken=None):  # noqa: ANN001, ANN202
    c = PreviewController(robot, ref, _cfg(), kin)
    if broken:
        _broken(c, broken)
    return run_ideal_episode(c, IdealThreeMassWorld(robot, ref, DT, **world_kw))


def test_zmp_tracking_on_the_synthetic_walk(robot, kin, walk_ref):
    """Ideal world in the loop with a plant error the controller does not know (trunk COM 20/15 mm
    off), 1.6 s preview: true ZMP tracking RMS <= 5 mm per axis -- and the same loop with zero gains
    (no correction: 0.6 × the COM error) or without the integral fails that bound."""
    log = _tracking(robot, kin, walk_ref, {"trunk_com_offset": PLANT_ERROR})
    assert np.all(log.rms_mm() <= 5.0), log.rms_mm()
    assert not np.any(np.isnan(log.zmp_meas_error))
    for how in ("zero", "no_integral"):
        assert np.any(_tracking(robot, kin, walk_ref, {"trunk_com_offset": PLANT_ERROR}, how).rms_mm() > 5.0), how


def test_zmp_tracking_on_the_table_7_1_plan(robot, kin, table71_ref):
    """The planner's table 7.1 plan with the ideal world in the loop and the same plant error:
    RMS <= 5 mm per axis; zero gains fail it."""
    if isinstance(table71_ref, str):
        pytest.skip(f"the planner cannot plan table 7.1 yet: {table71_ref[:160]}")
    log = _tracking(robot, kin, table71_ref, {"trunk_com_offset": PLANT_ERROR})
    assert np.all(log.rms_mm() <= 5.0), log.rms_mm()
    assert np.any(_tracking(robot, kin, table71_ref, {"trunk_com_offset": PLANT_ERROR}, "zero").rms_mm() > 5.0)


def test_preview_action_corrects_a_plan_whose_trunk_does_not_fit_the_plant(robot, kin):
    """A 4-step table 7.1 plan whose trunk the whole-body correction moved by ~5 cm, in the ideal
    three-mass world (so the plan's own trunk misses the reference by that much, ε ≠ 0) with the
    plant error on top: the controller must preview and integrate.  Its RMS error is below 20 / 8 mm,
    and 1.5 times worse at least on one axis with the preview gains zeroed or without the integral
    (measured: 14 / 5 mm; zero G 77 / 31 mm; K_s = 0 20 / 11 mm)."""
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.plan import make_plan

    plan = make_plan(WalkParams(n_steps=4), robot, kinematics=kin)
    assert plan.summary["published_three_mass_zmp_error_max_m"] > 0.02  # the plan's trunk is off for this plant
    ref = ReferenceTrajectory.from_plan(plan, robot, kin)
    world = {"trunk_com_offset": PLANT_ERROR}

    def run(wrong=None):  # noqa: ANN001, ANN202
        c = PreviewController(robot, ref, _cfg(), kin)
        if wrong is not None:
            c.apply(replace(c.prepared, gains=replace(c.gains, **wrong)))
        return run_ideal_episode(c, IdealThreeMassWorld(robot, ref, DT, **world)).rms_mm()

    ok = run()
    assert np.all(ok <= np.array([20.0, 8.0])), ok
    for wrong in ({"G": np.zeros_like(run_gains(robot).G)}, {"K_s": 0.0}):
        bad = run(wrong)
        assert np.any(bad > 1.5 * ok), (wrong, ok, bad)


def run_gains(robot):  # noqa: ANN001, ANN201
    """The default config's gains at the plan's trunk height (only the preview length matters here)."""
    cfg = _cfg()
    return gain_synthesis(cfg.dt, cfg.preview_steps, output_row(robot, 0.55), cfg.zmp_weight, cfg.jerk_weight)


def _steady(log, seconds=0.5):
    sel = log.t > log.t[-1] - seconds
    return np.mean(log.true_error[sel], axis=0), np.nanmean(log.zmp_meas_error[sel], axis=0)


def test_integral_action_removes_a_measurement_bias_from_the_measured_zmp(robot, kin, stand_ref):
    """A constant +20 mm bias on the measured ZMP (x and y): the MEASURED error converges
    (< 1 mm), so the TRUE ZMP settles 20 mm the other way -- integral action cannot tell a
    sensor bias from a real offset -- and the trunk correction is -bias · M / m_base."""
    bias = np.array([0.02, -0.02])
    c = PreviewController(robot, stand_ref, _cfg(), kin)
    log = run_ideal_episode(c, IdealThreeMassWorld(robot, stand_ref, DT, zmp_bias=bias))
    true_e, meas_e = _steady(log)
    assert np.all(np.abs(meas_e) < 1e-3)
    assert np.allclose(true_e, -bias, atol=1e-3)
    assert np.allclose(log.correction[-1], -bias * robot.total_mass / robot.trunk_mass, atol=1e-3)


def test_integral_action_removes_a_model_error_from_the_true_zmp(robot, kin, stand_ref):
    """A trunk COM 20 mm off base_link that the controller does not know: with ZMP feedback the
    TRUE error converges (< 1 mm); without it stays at m_base/M · 20 mm = 12 mm."""
    off = (0.02, 0.01, 0.0)
    for fb, expect in ((True, np.zeros(2)), (False, 0.6 * np.array(off[:2]))):
        c = PreviewController(robot, stand_ref, _cfg(zmp_feedback=fb), kin)
        log = run_ideal_episode(c, IdealThreeMassWorld(robot, stand_ref, DT, trunk_com_offset=off))
        true_e, _ = _steady(log)
        assert np.allclose(true_e, expect, atol=1e-3), (fb, true_e)


def test_walking_with_a_model_error_and_noise_still_tracks(robot, kin, walk_ref):
    """Trunk COM 15 mm off plus 2 mm ZMP noise during the synthetic walk: RMS <= 5 mm."""
    c = PreviewController(robot, walk_ref, _cfg(), kin)
    world = IdealThreeMassWorld(robot, walk_ref, DT, trunk_com_offset=(0.015, -0.01, 0.0), zmp_noise_std=0.002, seed=7)
    log = run_ideal_episode(c, world)
    assert np.all(log.rms_mm() <= 5.0), log.rms_mm()


def test_the_trunk_correction_never_exceeds_max_correction(robot, kin, stand_ref):
    """A 40 mm model error against a 10 mm limit: |δ| stays <= 10 mm per axis (clipped, the
    integral held), the command stays finite and the saturation is counted."""
    c = PreviewController(robot, stand_ref, _cfg(max_correction=0.01), kin)
    log = run_ideal_episode(c, IdealThreeMassWorld(robot, stand_ref, DT, trunk_com_offset=(0.04, -0.04, 0.0)))
    assert np.max(np.abs(log.correction)) <= 0.01 + 1e-12
    assert c.stats.saturated_corrections > 0
    assert np.allclose(np.abs(log.correction[-1]), 0.01)


def test_anti_windup_holds_only_the_saturated_axis(robot, kin, stand_ref):
    """A 40 mm model error in x against a 10 mm limit saturates x only: y's integral keeps working
    and removes y's 8 mm model error (true y error < 1 mm; held with x it would stay at 0.6 · 8 mm)."""
    c = PreviewController(robot, stand_ref, _cfg(max_correction=0.01), kin)
    log = run_ideal_episode(c, IdealThreeMassWorld(robot, stand_ref, DT, trunk_com_offset=(0.04, 0.008, 0.0)))
    true_e, _ = _steady(log)
    assert np.allclose(np.abs(log.correction[-1, 0]), 0.01)
    assert abs(true_e[1]) < 1e-3, true_e
    assert abs(log.correction[-1, 1]) < 0.01


def test_the_model_zmp_history_starts_at_the_plans_own_zmp(robot, kin, table71_ref):
    """With a delayed measurement (zmp_delay_ticks > 0) the model ZMP of the ticks before the walk is
    the plan's own ZMP at rest -- the whole-body one with plan_zmp_model = whole_body -- not the
    three-mass ZMP of the corrected trunk (~2 cm apart at table 7.1's start)."""
    if isinstance(table71_ref, str):
        pytest.skip(table71_ref[:160])
    for model in ("whole_body", "three_mass"):
        c = PreviewController(robot, table71_ref, _cfg(plan_zmp_model=model, zmp_delay_ticks=3), kin)
        c.start(0.0)
        g = c.prepared.grid
        want = c.plan_zmp(table71_ref, g, model)[0]
        hist = c.zmp_model_history
        np.testing.assert_allclose(hist, np.tile(want, (hist.shape[0], 1)), atol=1e-12)
    wb = np.asarray(kin.whole_body_zmp(g.t[:3], g.trunk_pos[:3], g.trunk_quat[:3], g.q[:3]))[0]
    assert np.linalg.norm(wb - g.zmp_model[0]) > 5e-3  # the two models disagree here: the test can tell


def test_from_topics_resamples_paths_onto_the_joint_trajectory_times(robot, kin, walk_ref):
    """Paths stamped at half the joint trajectory's rate are resampled onto its times (linear);
    a Path that does not cover the trajectory is refused."""
    t = walk_ref.t
    half = slice(None, None, 2)
    ref = ReferenceTrajectory.from_topics(
        robot, t, walk_ref.q, walk_ref.dq, t[half], walk_ref.zmp[half], t[half], walk_ref.trunk_pos[half],
        walk_ref.trunk_quat[half], kin,
    )
    assert ref.t.size == t.size
    assert np.allclose(ref.zmp[::2], walk_ref.zmp[::2], atol=1e-12)
    assert np.max(np.abs(ref.zmp - walk_ref.zmp)) < 5e-3  # linear over 10 ms of a 0.1 s transfer
    with pytest.raises(ReferenceTrajectoryError, match="covers"):
        ReferenceTrajectory.from_topics(
            robot, t, walk_ref.q, walk_ref.dq, t[:100], walk_ref.zmp[:100], t, walk_ref.trunk_pos,
            walk_ref.trunk_quat, kin,
        )


def test_the_measured_error_fed_to_the_integral_is_clipped(robot, kin):
    """With zmp_error_limit = 2 mm a 20 mm sensor bias is integrated at most 2 mm per tick: the
    correction builds up more slowly than unclipped, and the loop still settles (10 s stand)."""
    bias = np.array([0.02, 0.0])
    stand_ref = _stand_reference(robot, kin, duration=10.0)
    logs = {}
    for lim in (1.0, 0.002):
        c = PreviewController(robot, stand_ref, _cfg(zmp_error_limit=lim), kin)
        logs[lim] = run_ideal_episode(c, IdealThreeMassWorld(robot, stand_ref, DT, zmp_bias=bias))
    k = 20  # 0.1 s
    assert abs(logs[0.002].correction[k, 0]) < 0.5 * abs(logs[1.0].correction[k, 0])
    _, meas_e = _steady(logs[0.002])
    assert abs(meas_e[0]) < 1e-3
