"""The stateful walk aids the controller composes, as one part of its pipeline.

:class:`WalkAids` holds the four aids with state (force difference control, touchdown adaptation,
ankle damping control, swing foot feedback: one module each in :mod:`heeltoe_controller.stabilizer`),
gives each its frozen config and the plan's :class:`ContactGeometry` (``prepare``), clears them
for a new walk (``reset``) and runs their per-tick updates after the preview law (``update``),
in a fixed order: touchdown, force difference, ankle damping.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from heeltoe_controller.stabilizer.ankle_damping import AnkleDamping, AnkleDampingConfig
from heeltoe_controller.stabilizer.contact_geometry import ContactGeometry
from heeltoe_controller.stabilizer.force_difference import ForceDifferenceConfig, ForceDifferenceControl
from heeltoe_controller.stabilizer.swing_feedback import SwingFeedbackConfig, SwingFootFeedback
from heeltoe_controller.stabilizer.touchdown import TouchdownAdaptation, TouchdownConfig

if TYPE_CHECKING:
    from heeltoe_controller.controller_config import ControllerConfig


class WalkAids:
    """The four stateful walk aids (each does nothing when off); see the module docstring."""

    def __init__(self) -> None:
        self.force_difference = ForceDifferenceControl()
        self.touchdown = TouchdownAdaptation()
        self.ankle_damping = AnkleDamping()
        self.swing_feedback = SwingFootFeedback()

    def prepare(self, cfg: ControllerConfig, contact: ContactGeometry | None) -> None:
        """Each walk aid's config from ``cfg`` and the plan's contact tables (their state carries over)."""
        dt, thr = cfg.dt, cfg.contact_force_threshold
        self.force_difference.prepare(
            ForceDifferenceConfig(cfg.force_control_gain, cfg.force_control_time, cfg.force_control_limit, thr, dt),
            contact,
        )
        self.touchdown.prepare(TouchdownConfig(cfg.touchdown_adaptation, thr, dt), contact)
        self.ankle_damping.prepare(
            AnkleDampingConfig(cfg.ankle_damping, cfg.ankle_roll_damping, cfg.ankle_damping_time, thr, dt), contact
        )
        self.swing_feedback.prepare(
            SwingFeedbackConfig(cfg.swing_foot_feedback, cfg.swing_fade_time, dt, cfg.swing_fade_max_rate), contact
        )

    def reset(self) -> None:
        """A new walk: every aid's state cleared."""
        self.force_difference.reset()
        self.touchdown.reset()
        self.ankle_damping.reset()
        self.swing_feedback.reset()

    def update(
        self,
        k: int,
        k1: int,
        fz: np.ndarray,
        cop: Mapping[str, np.ndarray],
        ankle_poses: Mapping[str, tuple[np.ndarray, np.ndarray]],
    ) -> None:
        """The aids' state after the preview law of plan tick ``k`` (``k1``: the commanded tick k + 1,
        clipped to the grid); ``fz`` the feet's vertical forces (l, r) [N], ``cop`` the loaded feet's
        centres of pressure, ``ankle_poses`` the measured (R, p) of both ankles in odom."""
        self.touchdown.update(k, fz)
        self.force_difference.update(k1, fz)
        self.ankle_damping.update(k, fz, cop, ankle_poses)
