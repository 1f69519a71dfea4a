"""Touchdown adaptation (beyond the thesis): a landing foot that meets the ground early lands the
rest of its descent higher, instead of pushing on into the ground.

A foot is *armed* once its planned lowest sole edge h_i (heel or toe,
:mod:`heeltoe_controller.stabilizer.contact_geometry`) is more than ``ARM_HEIGHT`` up while in
swing.  An armed foot that the ankle sensor finds loaded (F_z,i > ``contact_force``) while its
planned lowest edge is still h_c = h_i[k] > 0 above the ground has met the ground h_c early: the
height offset o_i := h_c is taken (once per landing, the foot is disarmed), and the sole is
commanded

    Δz_i[k+1] = max(0, o_i - h_i[k+1])                                    [m, world z]

higher than planned: the foot holds the height it met the ground at while the plan descends the
rest, without a step.  The offset leaks away, do_i/dt = -o_i / ``TOUCHDOWN_LEAK``.  A foot that is
not in swing any more is disarmed.  Why: the planned heel approaches the ground tangentially
(its last 0.3 mm take ~40 ms) and the robot stands a few tenths of a millimetre lower than
planned on its compliant contacts, so the heel met the ground ~10 ms early and the
position-controlled leg pushed it on into a stiff contact (100-250 N on the front heel, ahead of
a reference still on the rear toe; measured effect: docs/experiments.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heeltoe_controller.stabilizer.contact_geometry import ContactGeometry
from heeltoe_controller.stabilizer.limits import check_range

TOUCHDOWN_LEAK = 1.0  # [s] time constant with which a touchdown height offset leaks away
ARM_HEIGHT = 1e-3  # [m] planned lowest-edge height above which a swing foot is armed


@dataclass(frozen=True)
class TouchdownConfig:
    enabled: bool = False
    contact_force: float = 20.0  # [N] a foot above this F_z is loaded
    dt: float = 0.005  # Δt [s], the control period

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"touchdown adaptation: enabled = {self.enabled!r} must be a bool")
        check_range("touchdown adaptation", "contact_force", self.contact_force, 0.0)
        check_range("touchdown adaptation", "dt", self.dt, 0.0, positive=True)


class TouchdownAdaptation:
    """State per foot (l, r): the height offset o_i [m] (:attr:`offset`) and whether it is armed."""

    def __init__(self, config: TouchdownConfig | None = None) -> None:
        self.config = config or TouchdownConfig()
        self.geometry: ContactGeometry | None = None
        self.offset = np.zeros(2)
        self.armed = [False, False]

    def prepare(self, config: TouchdownConfig, geometry: ContactGeometry | None) -> None:
        """Take a new config and plan (between ticks); the state carries over."""
        self.config = config
        self.geometry = geometry

    def reset(self) -> None:
        self.offset = np.zeros(2)
        self.armed = [False, False]

    def update(self, k: int, fz: np.ndarray) -> None:
        """One step at grid tick ``k`` with the feet's vertical forces ``fz`` (l, r) [N]."""
        cfg, geo = self.config, self.geometry
        if not cfg.enabled or geo is None:
            return
        low, sw = geo.lowest_edge, geo.in_swing
        for i in range(2):
            if sw[k, i] and low[k, i] > ARM_HEIGHT:
                self.armed[i] = True
            if self.armed[i] and fz[i] > cfg.contact_force and low[k, i] > 0.0:
                self.offset[i] = float(low[k, i])
                self.armed[i] = False
            elif not sw[k, i]:
                self.armed[i] = False
            self.offset[i] -= cfg.dt * self.offset[i] / TOUCHDOWN_LEAK

    def sole_z_shift(self, i: int, k1: int) -> float:
        """Δz_i [m] (world z) of foot i's commanded sole at grid tick ``k1``."""
        o = float(self.offset[i])
        if o > 0.0 and self.geometry is not None:  # hold the height the foot met the ground at
            o = max(0.0, o - float(self.geometry.lowest_edge[k1, i]))
        return o
