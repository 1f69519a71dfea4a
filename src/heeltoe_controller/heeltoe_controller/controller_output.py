"""What one controller tick answers (thesis ch. 5, step 5 of the tick) and its counters.

:class:`ControllerOutput` -- the joint command (the desired state at t_{k+1}), the measured,
reference and model ZMP at t_k, the state, the trunk command (planned trunk + the correction
δ of eq. 5.16) and the plan tick; :class:`TrunkCommand`; :class:`ControllerStats` -- the
diagnostics counters (invalid observations, missed ticks, IK saturations, ...); :func:`held_output` --
what a tick that holds the last safe command answers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heeltoe_msgs_py.types import JointCommand


@dataclass(frozen=True)
class TrunkCommand:
    position: np.ndarray  # (3,) commanded base_link position in odom [m]
    velocity: np.ndarray  # (3,) [m/s]
    correction: np.ndarray  # (2,) δ (x, y) [m]


@dataclass(frozen=True)
class ControllerOutput:
    command: JointCommand
    zmp_measured: np.ndarray | None  # (2,) [m] in odom, None = undefined (no foot loaded)
    zmp_reference: np.ndarray  # (2,) [m] reference at the observation time
    zmp_error: np.ndarray | None  # (2,) measured - reference [m] (None if undefined)
    zmp_model: np.ndarray  # (2,) model-predicted ZMP of the commanded motion at t_k [m]
    state: str
    trunk_command: TrunkCommand
    tick: int  # plan tick k (-1 before the walk)
    trunk_position_estimate: np.ndarray | None = None  # (3,) [m]
    note: str = ""  # why the last safe command was held, if it was


@dataclass
class ControllerStats:
    """Counters for diagnostics."""

    ticks: int = 0
    invalid_observations: int = 0
    missed_ticks: int = 0
    ik_saturations: int = 0
    zmp_undefined: int = 0
    saturated_corrections: int = 0
    last_reason: str = ""


def held_output(
    command: JointCommand, last: ControllerOutput | None, zmp_first: np.ndarray, state: str, why: str
) -> ControllerOutput:
    """What a tick that holds ``command`` (FAULT, FALLEN, an invalid observation or command)
    answers: the last output's reference, trunk command and tick (before any: ``zmp_first``, a
    zero trunk command, tick -1), no measurement, and the reason ``why``."""
    zref = last.zmp_reference if last is not None else zmp_first.copy()
    trunk = last.trunk_command if last is not None else TrunkCommand(np.zeros(3), np.zeros(3), np.zeros(2))
    tick = last.tick if last is not None else -1
    return ControllerOutput(command, None, zref, None, zref, state, trunk, tick, note=why)


def tick_output(command: JointCommand, zmp_measured: np.ndarray | None, zmp_reference: np.ndarray,
                zmp_model: np.ndarray, state: str, trunk: TrunkCommand, tick: int,
                trunk_position_estimate: np.ndarray) -> ControllerOutput:
    """What a tick that computed ``command`` answers; the ZMP error is measured - reference
    (None while the measured ZMP is undefined)."""
    zmp_error = None if zmp_measured is None else zmp_measured - zmp_reference
    return ControllerOutput(command, zmp_measured, zmp_reference, zmp_error, zmp_model, state, trunk, tick,
                            trunk_position_estimate)
