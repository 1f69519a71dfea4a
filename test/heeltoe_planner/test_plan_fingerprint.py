"""The vectorised planner reproduces the plans of the per-sample code it replaced (issue #13,
item 4): every plan array within 1e-9 of the stored fingerprint (plan_fingerprint.py), and the
batched whole-body ZMP equals Pinocchio's per-sample centroidal momentum within 1e-9 m."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import numpy as np  # noqa: E402
from plan_fingerprint import DATA, compare, compare_arrays, plan_arrays, scenarios  # noqa: E402

REF = json.loads(DATA.read_text())


@pytest.fixture(scope="module")
def plans():
    return scenarios()


@pytest.mark.parametrize("name", sorted(REF))
def test_plan_equals_fingerprint(plans, name):
    errs = compare(REF[name], plans[name])
    assert not errs, f"{name}: " + "; ".join(errs[:10])


class PerSampleKinematics:
    """A RobotKinematics whose whole-body ZMP is Pinocchio's, sample by sample (the old path)."""

    def __init__(self, kin):
        self._kin = kin

    def __getattr__(self, name):
        return getattr(self._kin, name)

    def whole_body_zmp(self, *args, **kw):
        return self._kin.whole_body_zmp(*args, per_sample=True)


def test_whole_body_zmp_equals_pinocchio_per_sample(plans):
    """The batched centroidal momentum equals Pinocchio's per sample (upright, yawed, tilted)."""
    from heeltoe_model.kinematics import RobotKinematics

    p = plans["table71"]
    kin = RobotKinematics(p.robot)
    n = p.t.size
    roll, yaw = 0.05 * np.sin(p.t), 0.3 * np.sin(0.5 * p.t)
    sr, cr, sy, cy = np.sin(roll / 2), np.cos(roll / 2), np.sin(yaw / 2), np.cos(yaw / 2)
    tilted = np.column_stack([sr * cy, sr * sy, cr * sy, cr * cy])
    for quat, q in ((p.trunk_quat, p.q), (tilted, p.q + 0.05 * np.sin(3.0 * p.t)[:, None])):
        a = kin.whole_body_zmp(p.t, p.trunk_pos, quat, q)
        b = kin.whole_body_zmp(p.t, p.trunk_pos, quat, q, per_sample=True)
        assert a.shape == (n, 2)
        assert np.max(np.abs(a - b)) < 1e-10


@pytest.mark.parametrize("name", ["table71", "continue_ds2"])
def test_plan_equals_the_per_sample_whole_body_path(plans, name):
    """Every array of the plan (full length) equals the plan made with Pinocchio's per-sample
    whole-body ZMP within the tolerances of plan_fingerprint.tolerance."""
    from heeltoe_model.kinematics import RobotKinematics
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.continuation import continuation_footsteps, continue_plan
    from heeltoe_planner.plan import make_plan

    robot = load_robot()
    slow = PerSampleKinematics(RobotKinematics(robot))
    base = make_plan(WalkParams(), robot, kinematics=slow)
    old = base
    if name == "continue_ds2":
        steps = continuation_footsteps(base, 2, base.params, cmd=(0.4, 0.0, 0.1), n_steps=3, robot=robot)
        old = continue_plan(base, 2, steps, kinematics=slow)
    new, ref = plan_arrays(plans[name]), plan_arrays(old)
    assert set(new) == set(ref)
    errs = [e for k in ref if (e := compare_arrays(k, new[k], ref[k])) is not None]
    assert not errs, "; ".join(errs)
