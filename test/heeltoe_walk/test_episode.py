"""The one in-process closed loop (heeltoe_walk.episode): its phases against a scripted controller
and a counting backend (no physics, no ROS), its figures against closed forms, the backend seam."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heeltoe_controller.controller_output import ControllerOutput, TrunkCommand
from heeltoe_msgs_py.types import JointCommand, Observation, Wrench
from heeltoe_sim.backend_protocol import Backend
from heeltoe_walk.episode import episode_figures, run_episode, zmp_rms_mm
from heeltoe_walk.metrics import SupportTicks, zmp_metrics

DT = 0.005


def _obs(t: float, x: float = 0.0) -> Observation:
    z3, w = np.zeros(3), Wrench(force=np.zeros(3), torque=np.zeros(3))
    return Observation(t=t, q=np.zeros(12), dq=np.zeros(12), tau=np.zeros(12), wrench_l=w, wrench_r=w,
                       imu_orientation=np.array([0.0, 0.0, 0.0, 1.0]), imu_angular_velocity=z3,
                       imu_linear_acceleration=z3, base_position=np.array([x, 0.0, 0.5]),
                       base_orientation=np.array([0.0, 0.0, 0.0, 1.0]), base_linear_velocity=z3,
                       base_angular_velocity=z3)


class CountingBackend:
    """t = k DT; the joints reach each command but joint 0 (1 mrad short); records pushes and close."""

    def __init__(self, fail_at: int | None = None) -> None:
        self.k, self.fail_at = 0, fail_at
        self.pushes: list[tuple[float, list[float]]] = []
        self.closed = 0

    def reset(self) -> Observation:
        self.k = 0
        return _obs(0.0)

    def step(self, command: JointCommand) -> Observation:
        self.k += 1
        if self.fail_at is not None and self.k >= self.fail_at:
            raise RuntimeError("engine failure")
        o = _obs(self.k * DT, x=0.01 * self.k)
        o.q[:] = command.position
        o.q[0] -= 1e-3
        return o

    def push(self, force_xyz: list[float]) -> None:
        self.pushes.append((self.k * DT, list(force_xyz)))

    def close(self) -> None:
        self.closed += 1


class ScriptedController:
    """IDLE until start; WALKING for ``walk_ticks`` ticks (measured ZMP = reference + (3, -4) mm),
    then DONE; FALLEN at tick ``fall_tick`` of the walk."""

    def __init__(self, walk_ticks: int = 10, fall_tick: int | None = None) -> None:
        self.state, self.t0 = "IDLE", math.nan
        self.walk_ticks, self.fall_tick = walk_ticks, fall_tick
        self.started_at: list[float] = []
        self.updates = 0

    def start(self, t: float) -> None:
        self.state, self.t0 = "WALKING", t
        self.started_at.append(t)

    def update(self, obs: Observation, t: float) -> ControllerOutput:
        self.updates += 1
        k = -1 if self.state == "IDLE" else int(round((t - self.t0) / DT))
        if self.state == "WALKING" and k >= self.walk_ticks:
            self.state = "DONE"
        if self.fall_tick is not None and k == self.fall_tick:
            self.state = "FALLEN"
        ref = np.array([0.01 * k, 0.0])
        meas = ref + np.array([3e-3, -4e-3]) if self.state == "WALKING" else None
        return ControllerOutput(
            command=JointCommand(np.full(12, 0.1), np.zeros(12)), zmp_measured=meas, zmp_reference=ref,
            zmp_error=None if meas is None else meas - ref, zmp_model=ref, state=self.state,
            trunk_command=TrunkCommand(np.zeros(3), np.zeros(3), np.zeros(2)), tick=k,
        )


def test_the_walk_starts_at_start_time_pushes_are_given_when_due_and_the_backend_is_closed() -> None:
    b, c = CountingBackend(), ScriptedController(walk_ticks=10)
    before: list[float] = []
    res = run_episode(c, b, start_time=0.1, end_time=0.1975, pushes=[(0.15, 0.0, 20.0), (0.12, 10.0, 0.0)],
                      tick_hook=lambda ctrl, t: before.append(t), goal_xy=np.array([0.0, 0.0]))
    assert c.started_at == [pytest.approx(0.1)]
    assert [t for t, _ in b.pushes] == [pytest.approx(0.12), pytest.approx(0.15)]  # sorted by time
    assert b.pushes[0][1] == [10.0, 0.0, 0.0] and b.pushes[1][1] == [0.0, 20.0, 0.0]
    assert b.closed == 1
    assert len(before) == c.updates == 40  # t = 0 .. 0.195: every observation before end_time
    assert res.rows.shape == (10, 6) and res.trace and len(res.trace) == 10  # the WALKING ticks
    assert res.commands.shape == (20, 13)  # WALKING and DONE ticks
    assert res.fell_at is None and res.last.t == pytest.approx(0.2)
    assert res.figures["final_err_cm"] == pytest.approx(100 * 0.01 * 40)


def test_the_figures_are_the_closed_forms() -> None:
    res = run_episode(ScriptedController(walk_ticks=10), CountingBackend(), start_time=0.0, end_time=0.0975)
    f = res.figures
    assert f["zmp_rms_mm"] == [3.0, 4.0] and f["zmp_p95_mm"] == [3.0, 4.0]  # a constant error
    assert f["ticks"] == 10 and f["final_err_cm"] is None
    # joint 0 is 1 mrad short on every step: RMS over 12 joints = 1 / sqrt(12) mrad
    assert f["q_err_max_mrad"] == 1.0 and f["q_err_rms_mrad"] == round(1.0 / math.sqrt(12.0), 2)


def test_a_fall_stops_the_episode_before_that_tick_is_recorded() -> None:
    b, c = CountingBackend(), ScriptedController(walk_ticks=50, fall_tick=5)
    seen: list[str] = []
    res = run_episode(c, b, start_time=0.0, end_time=1.0, post_hook=lambda ctrl, obs, out, t: seen.append(out.state))
    assert res.fell_at == pytest.approx(5 * DT) and res.figures["fell_at"] == res.fell_at
    assert seen[-1] == "FALLEN"  # the post hook sees the fall tick
    assert len(res.rows) == 5 and b.closed == 1


def test_settle_after_done_ends_the_episode_and_the_record_hook_sees_the_started_ticks() -> None:
    c = ScriptedController(walk_ticks=10)
    states: list[str] = []
    run_episode(c, CountingBackend(), start_time=0.02, end_time=10.0, settle_after_done=0.0525,
                record_hook=lambda obs, out, update_s: states.append(out.state))
    assert states.count("WALKING") == 10
    assert states.count("DONE") == 11  # DONE at t_done .. t_done + 0.05 s
    assert "IDLE" not in states  # nothing before the start


def test_an_engine_error_still_closes_the_backend() -> None:
    b = CountingBackend(fail_at=3)
    with pytest.raises(RuntimeError, match="engine failure"):
        run_episode(ScriptedController(), b, end_time=1.0)
    assert b.closed == 1


def test_the_zmp_rms_is_the_node_metrics_function() -> None:
    err = np.random.default_rng(1).normal(scale=0.01, size=(500, 2))
    none = SupportTicks(t=np.zeros(0), zmp_xy=np.zeros((0, 2)), margin=np.zeros(0), bounds=np.zeros((0, 4)),
                        polygons=[])
    m = zmp_metrics(err, none)
    assert zmp_rms_mm(err).tolist() == [m["zmp_rms_x_mm"], m["zmp_rms_y_mm"]]
    assert np.all(np.isnan(zmp_rms_mm(np.zeros((0, 2)))))
    f = episode_figures(np.zeros((0, 6)), np.zeros((0, 12)), None, None)
    assert f["ticks"] == 0 and f["zmp_p95_mm"] is None and all(math.isnan(v) for v in f["zmp_rms_mm"])


def test_the_backends_and_the_ideal_world_are_backends(robot) -> None:
    from heeltoe_controller.ideal_model import IdealModelError, IdealThreeMassWorld
    from heeltoe_controller.reference import synthetic_walk
    from heeltoe_sim.backend import PyBulletBackend
    from heeltoe_sim.mujoco_backend import MuJoCoBackend

    for cls in (PyBulletBackend, MuJoCoBackend, IdealThreeMassWorld, CountingBackend):
        assert all(callable(getattr(cls, name, None)) for name in ("reset", "step", "push", "close")), cls
    world = IdealThreeMassWorld(robot, synthetic_walk(robot), DT)
    assert isinstance(world, Backend)
    with pytest.raises(IdealModelError, match=r"push \[5.0, 0.0, 0.0\] N.*cannot be pushed"):
        world.push([5.0, 0.0, 0.0])
