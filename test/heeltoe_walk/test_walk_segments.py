"""walk_segments: the walks of a recording and the plan each ended with (synthetic messages)."""

from __future__ import annotations

from types import SimpleNamespace as NS

from heeltoe_msgs_py.contract import NODE_CONTROLLER, TOPIC_DIAGNOSTICS, TOPIC_PLAN_COM, TOPIC_PLAN_JOINT_TRAJECTORY
from heeltoe_msgs_py.plan_id import format_plan_id, parse_plan_id
from heeltoe_walk.walk_segments import controller_walks, summarise_segments, walk_segments


def _stamp(ns: int) -> NS:
    return NS(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _diag(state: str, seq: str, start: str) -> NS:
    kv = [NS(key="state", value=state), NS(key="plan_seq", value=seq), NS(key="walk_start_s", value=start)]
    return NS(status=[NS(name=f"/{NODE_CONTROLLER}", values=kv), NS(name="/heeltoe_sim", values=kv)])


def _traj(seq: int, splice: float | None, stamp_ns: int) -> NS:
    return NS(header=NS(frame_id=format_plan_id("whole_body", seq, splice), stamp=_stamp(stamp_ns)))


def _recording() -> dict:
    diags = [_diag("IDLE", "1", "n/a"), _diag("WALKING", "1", "3.000000"), _diag("WALKING", "2", "3.000000"),
             _diag("DONE", "2", "3.000000"), _diag("WALKING", "4", "9.500000"), _diag("DONE", "4", "9.500000"),
             _diag("WALKING", "x", "9.5")]  # malformed: skipped
    trajs = [_traj(1, None, 100), _traj(2, 2.6, 200), _traj(3, 4.6, 300), _traj(4, None, 400)]
    coms = [NS(header=NS(stamp=_stamp(s))) for s in (100, 200, 300, 400)]
    return {TOPIC_DIAGNOSTICS.name: [(i, d) for i, d in enumerate(diags)],
            TOPIC_PLAN_JOINT_TRAJECTORY.name: [(i, t) for i, t in enumerate(trajs)],
            TOPIC_PLAN_COM.name: [(i, c) for i, c in enumerate(coms)]}


def test_each_walk_gets_the_newest_plan_it_ran_and_that_plans_paths():
    rec = _recording()
    assert controller_walks(rec) == [(3.0, 2), (9.5, 4)]  # update 3 was never run (refused / superseded)
    segs = walk_segments(rec)
    assert [(s.walk_start, s.plan_seq) for s in segs] == [(3.0, 2), (9.5, 4)]
    traj = segs[0].plan[TOPIC_PLAN_JOINT_TRAJECTORY.name][0][1]
    com = segs[0].plan[TOPIC_PLAN_COM.name][0][1]
    assert parse_plan_id(traj.header.frame_id).seq == 2
    assert com.header.stamp.nanosec == 200  # the paths of the same plan (same header stamp)


def test_a_walk_whose_plan_was_not_recorded_is_left_out_and_the_summary_takes_the_worst():
    rec = _recording()
    rec[TOPIC_PLAN_JOINT_TRAJECTORY.name] = rec[TOPIC_PLAN_JOINT_TRAJECTORY.name][:2]  # no plan 4
    assert [s.plan_seq for s in walk_segments(rec)] == [2]
    segs = [{"plan_seq": 2, "metrics": {"zmp_rms_x_mm": 9.0, "zmp_rms_y_mm": 15.0, "zmp_inside_fraction": 0.99,
                                         "foot_pitch_max_error_deg": 0.3, "fell": False}},
            {"plan_seq": 4, "metrics": {"zmp_rms_x_mm": 12.0, "zmp_rms_y_mm": 7.0, "zmp_inside_fraction": 1.0,
                                         "foot_pitch_max_error_deg": None, "fell": False}}]
    s = summarise_segments(segs)
    assert s == {"walks": 2, "plan_seqs": [2, 4], "zmp_rms_x_mm": 12.0, "zmp_rms_y_mm": 15.0,
                 "zmp_inside_fraction": 0.99, "foot_pitch_max_error_deg": 0.3, "fell": False}
