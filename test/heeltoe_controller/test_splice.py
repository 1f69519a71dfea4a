"""Plan updates while walking (heeltoe_controller.splice, issue #14): the controller core with the
ideal three-mass world, no ROS.  The committed plan is a 4-step footstep plan (three-mass trunk);
the update continues it at DS_2 with shorter steps (heeltoe_planner.continuation)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from heeltoe_controller.controller import PreviewController
from heeltoe_controller.controller_config import ControllerConfig
from heeltoe_controller.ideal_model import IdealThreeMassWorld
from heeltoe_controller.reference import ReferenceTrajectory
from heeltoe_controller.splice import (
    LATE,
    REFUSED,
    SpliceRefused,
    SpliceStats,
    apply_update,
    mismatch,
    offer,
    prepare_update,
)
from heeltoe_model.walk_params import WalkParams
from heeltoe_planner.continuation import continuation_footsteps, continue_plan, splice_times
from heeltoe_planner.turning import plan_footsteps, straight_footsteps

DT = 0.005
P = WalkParams(n_steps=4)
K = 2


@pytest.fixture(scope="module")
def plans(robot, kin):
    old = plan_footsteps(straight_footsteps(P), P, robot, kinematics=kin, whole_body_iterations=0)
    p2 = replace(P, step_length=0.45)
    steps = continuation_footsteps(old, K, p2, cmd=(0.45, 0.0, 0.0), n_steps=2, robot=robot)
    new = continue_plan(old, K, steps, p2, kinematics=kin)
    t_s = dict(splice_times(old))[K]
    return old, new, t_s


@pytest.fixture(scope="module")
def refs(robot, kin, plans):
    old, new, t_s = plans
    return ReferenceTrajectory.from_plan(old, robot, kin), ReferenceTrajectory.from_plan(new, robot, kin), t_s


def _cfg(**kw) -> ControllerConfig:
    kw.setdefault("plan_zmp_model", "three_mass")  # the ideal world's ZMP is the three-mass one
    kw.setdefault("zmp_delay_ticks", 1)
    return ControllerConfig(**kw)


def _walk(robot, kin, ref, new_ref=None, t_s=None, offer_at=None, stats=None):
    """Walk ``ref`` in the ideal world; at plan time ``offer_at`` prepare and offer ``new_ref``
    (the world follows the plan the controller runs).  Returns (commands (T, 12), ticks, ctrl)."""
    c = PreviewController(robot, ref, _cfg(), kin)
    world = IdealThreeMassWorld(robot, ref, DT)
    obs = world.reset()
    c.start(0.0)
    cmds, ticks = [], []
    offered = False
    while c.state == "WALKING":
        if new_ref is not None and not offered and obs.t >= offer_at - 1e-9:
            offered = True
            upd = prepare_update(c, new_ref, t_s, seq=1)
            if offer(c, upd, stats):
                world.reference = new_ref
                world._grid = new_ref.grid(DT, pad_steps=2)
        out = c.update(obs, obs.t)
        cmds.append(out.command.position.copy())
        ticks.append(out.tick)
        obs = world.step(out.command)
    return np.array(cmds), np.array(ticks), c


def test_an_update_is_spliced_in_while_walking_without_a_jump(robot, kin, refs, plans):
    ref_old, ref_new, t_s = refs
    stats = SpliceStats()
    cmds, ticks, c = _walk(robot, kin, ref_old, ref_new, t_s, offer_at=t_s - 0.3, stats=stats)
    assert (stats.received, stats.applied, stats.late, stats.refused) == (1, 1, 0, 0)
    assert stats.running_seq == 1 and stats.last_splice_tick == round(t_s / DT)
    assert c.reference is ref_new and c.state == "DONE"
    assert ticks[-1] == ref_new.grid(DT).n_plan - 2  # walked to the end of the NEW plan (DONE answering its last sample)
    assert abs(ref_new.t_end - ref_old.t_end) > 0.5 or not np.allclose(ref_new.trunk_pos[-1], ref_old.trunk_pos[-1])
    step = np.max(np.abs(np.diff(cmds, axis=0)), axis=1)
    ks = int(round(t_s / DT))
    window = step[ks - 20 : ks + 20]
    own = float(np.max(np.abs(np.diff(plans[0].q, axis=0))))  # the fixed plan's largest sample-to-sample change
    assert window.max() < own
    # the walk before the splice answered exactly what a walk without an update answers up to the
    # offer (the law state is kept: nothing restarts)
    ref_cmds, _, _ = _walk(robot, kin, ref_old)
    k_offer = int(round((t_s - 0.3) / DT))
    assert np.array_equal(cmds[:k_offer], ref_cmds[:k_offer])
    assert np.max(np.abs(cmds[k_offer:ks] - ref_cmds[k_offer:ks])) < 1e-3  # only the preview's future differs
    assert np.max(np.abs(cmds[ks + 50] - ref_cmds[ks + 50])) > 1e-3  # ... and after the splice the walk differs


def test_a_late_update_is_refused_and_the_walk_goes_on(robot, kin, refs):
    ref_old, ref_new, t_s = refs
    stats = SpliceStats()
    cmds, ticks, c = _walk(robot, kin, ref_old, ref_new, t_s, offer_at=t_s, stats=stats)
    assert (stats.received, stats.applied, stats.late, stats.refused) == (1, 0, 1, 0)
    assert "late" in stats.last_reason and stats.running_seq == -1
    assert c.reference is ref_old and c.state == "DONE"
    assert ticks[-1] == ref_old.grid(DT).n_plan - 2


def test_update_checks(robot, kin, refs):
    ref_old, ref_new, t_s = refs
    c = PreviewController(robot, ref_old, _cfg(), kin)
    upd = prepare_update(c, ref_new, t_s, seq=3)
    assert upd.mismatch < 1e-9 and upd.splice_tick == round(t_s / DT)
    with pytest.raises(SpliceRefused, match="while IDLE") as info:  # not walking
        apply_update(c, upd)
    assert info.value.kind == REFUSED
    c.start(0.0)
    apply_update(c, upd)
    assert c.reference is ref_new
    with pytest.raises(SpliceRefused, match="superseded"):  # prepared against the old plan
        apply_update(c, upd)
    # an update that is not a continuation of the running plan
    bad_q = ref_new.q.copy()
    bad_q[100, 3] += 0.01
    bad = ReferenceTrajectory(robot, ref_new.t, bad_q, ref_new.dq, ref_new.zmp, ref_new.trunk_pos, ref_new.trunk_quat, kin)
    c2 = PreviewController(robot, ref_old, _cfg(), kin)
    with pytest.raises(SpliceRefused, match="disagrees.*q differs") as info:
        prepare_update(c2, bad, t_s)
    assert info.value.kind == REFUSED
    assert mismatch(c2.prepared.grid, c2.prepare(c2.config, bad).grid, 99)[0] == 0.0  # before the change: agree
    for ts in (float("nan"), -1.0, 1e3):
        with pytest.raises(SpliceRefused, match="splice time"):
            prepare_update(c2, ref_new, ts)
    # late: the next tick is past the splice
    c2.start(0.0)
    c2._k_prev = upd.splice_tick  # as after walking to the splice tick
    u2 = prepare_update(c2, ref_new, t_s)
    with pytest.raises(SpliceRefused, match="late") as info:
        apply_update(c2, u2)
    assert info.value.kind == LATE and c2.reference is ref_old
