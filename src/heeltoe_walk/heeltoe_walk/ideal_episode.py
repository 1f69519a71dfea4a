"""The controller core against the ideal three-mass world (tests, benchmarks): one
:func:`heeltoe_walk.episode.run_episode` with
:class:`heeltoe_controller.ideal_model.IdealThreeMassWorld` as the backend, recording the world's
true ZMP next to the controller's measured one.  No ROS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heeltoe_controller.controller_output import ControllerOutput
from heeltoe_controller.ideal_model import IdealModelError, IdealThreeMassWorld
from heeltoe_msgs_py.types import Observation
from heeltoe_walk.episode import run_episode, zmp_rms_mm

MAX_TIME_S = 600.0  # [s] an ideal episode that never reaches DONE stops at this observation time


@dataclass(frozen=True)
class IdealEpisodeLog:
    """One ideal-world episode; rows are the control ticks from the start (plus ``settle`` s after DONE).

    ``zmp_true`` is the world's three-mass ZMP at ``t_zmp`` (one tick before the observation)
    and ``zmp_ref`` the reference at that same time, so ``zmp_true - zmp_ref`` is the true
    tracking error; ``zmp_meas_error`` is what the controller measured (NaN when undefined).
    """

    t: np.ndarray  # (K,) observation times [s]
    t_zmp: np.ndarray  # (K,)
    zmp_true: np.ndarray  # (K, 2)
    zmp_ref: np.ndarray  # (K, 2)
    zmp_meas_error: np.ndarray  # (K, 2)
    correction: np.ndarray  # (K, 2) trunk correction δ [m]
    tick_s: np.ndarray  # (K,) wall time of each controller update [s]
    states: tuple[str, ...]

    @property
    def true_error(self) -> np.ndarray:
        return self.zmp_true - self.zmp_ref

    def rms_mm(self) -> np.ndarray:
        """RMS of the true tracking error per axis [mm] (:func:`heeltoe_walk.episode.zmp_rms_mm`:
        the node-run metrics' ZMP RMS)."""
        return zmp_rms_mm(self.true_error)


def run_ideal_episode(controller: object, world: IdealThreeMassWorld, *, start_time: float = 0.0,
                      settle: float = 0.0, max_time: float = MAX_TIME_S) -> IdealEpisodeLog:
    """Reset ``world``, start the walk at ``start_time`` [s], tick until DONE (+ ``settle`` [s]),
    a fall or ``max_time``; the log of the ticks from the start on."""
    ref_zmp = world.reference_grid.zmp  # the same grid the world anchors on
    n_plan = world.reference_grid.n_plan
    rows: list[tuple[object, ...]] = []
    told = [False]

    def tell_start(_ctrl: object, _t: float) -> None:  # the world learns the walk's start after its reset
        if not told[0]:
            world.start_walk(start_time)
            told[0] = True

    def record(obs: Observation, out: ControllerOutput, update_s: float) -> None:
        k = int(round((world.true_zmp_time - start_time) / world.dt))
        k = max(0, min(k, n_plan - 1))
        me = out.zmp_error if out.zmp_error is not None else np.full(2, np.nan)
        rows.append((obs.t, world.true_zmp_time, world.true_zmp.copy(), ref_zmp[k].copy(), me,
                     out.trunk_command.correction.copy(), update_s, out.state))

    run_episode(controller, world, start_time=start_time, end_time=max_time, tick_hook=tell_start,
                record_hook=record, settle_after_done=settle)
    if not rows:
        raise IdealModelError("the walk never started (start_time beyond max_time?)")
    cols = list(zip(*rows, strict=True))
    return IdealEpisodeLog(
        t=np.array(cols[0]),
        t_zmp=np.array(cols[1]),
        zmp_true=np.array(cols[2]),
        zmp_ref=np.array(cols[3]),
        zmp_meas_error=np.array(cols[4]),
        correction=np.array(cols[5]),
        tick_s=np.array(cols[6]),
        states=tuple(str(s) for s in cols[7]),
    )
