"""Foot force difference control (Kajita et al. 2010; beyond the thesis).

A position-controlled robot with both feet on the ground is statically indeterminate: how the
load splits between the feet -- and with it the ZMP in double support, where the feet touch only
along their heel / toe edges and cannot shift their own centre of pressure -- is set by millimetre
errors of the relative foot heights, not by the plan.  The desired split follows the reference
ZMP p_ref: α_r of :func:`heeltoe_controller.stabilizer.contact_geometry.load_share_right` in
double support, 1 if only r is in planned contact, 0 if only l is,

    ΔF_d = (2 α_r - 1) (F_l + F_r),   ΔF = F_r - F_l                      [N]

and the relative foot height Δz [m] (right sole down by Δz/2, left sole up by Δz/2, along the
world z axis) follows

    dΔz/dt = K_f (ΔF_d - ΔF) - Δz / T_f,   |Δz| <= limit

(explicit Euler, one step Δt per tick).  In single support the same law lifts a swing foot that
touches the ground early (its desired force is 0), instead of letting it carry load ahead of the
plan.  With both feet flat (start, end, flat-foot double support) each foot can shift its own
centre of pressure, so the split is not the only way to the ZMP -- and with 2 x 4 stiff contact
corners the loop gain is twice an edge's: there Δz only leaks.  Nothing acts while the feet carry
together no more than ``contact_force`` (the robot in the air, sensors unloaded).  What it did to
the PyBullet walk, and the gains tried: docs/experiments.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heeltoe_controller.stabilizer.contact_geometry import ContactGeometry
from heeltoe_controller.stabilizer.limits import check_range


@dataclass(frozen=True)
class ForceDifferenceConfig:
    gain: float = 0.0  # K_f [m/(N s)] (0: off)
    time: float = 0.05  # T_f [s], the leak
    limit: float = 0.01  # |Δz| limit [m]
    contact_force: float = 20.0  # [N] below this total vertical force nothing acts
    dt: float = 0.005  # Δt [s], the control period

    def __post_init__(self) -> None:
        check_range("force difference control", "gain", self.gain, 0.0)
        check_range("force difference control", "time", self.time, 0.0, positive=True)
        check_range("force difference control", "limit", self.limit, 0.0)
        check_range("force difference control", "contact_force", self.contact_force, 0.0)
        check_range("force difference control", "dt", self.dt, 0.0, positive=True)

    @property
    def enabled(self) -> bool:
        return self.gain > 0.0


class ForceDifferenceControl:
    """State: the relative foot height Δz [m] (:attr:`dz`); see the module docstring."""

    def __init__(self, config: ForceDifferenceConfig | None = None) -> None:
        self.config = config or ForceDifferenceConfig()
        self.geometry: ContactGeometry | None = None
        self.dz = 0.0

    def prepare(self, config: ForceDifferenceConfig, geometry: ContactGeometry | None) -> None:
        """Take a new config and plan (between ticks); Δz carries over."""
        self.config = config
        self.geometry = geometry

    def reset(self) -> None:
        self.dz = 0.0

    def update(self, k: int, fz: np.ndarray) -> None:
        """One step at grid tick ``k`` with the feet's vertical forces ``fz`` (l, r) [N]."""
        cfg, geo = self.config, self.geometry
        if not cfg.enabled or geo is None:
            return
        f = np.maximum(fz, 0.0)
        ftot = float(f[0] + f[1])
        if ftot <= cfg.contact_force:
            return
        contact = geo.grid.contact
        cl, cr = bool(contact[k, 0]), bool(contact[k, 1])
        if cl and cr:
            if bool(geo.both_flat[k]):
                self.dz -= cfg.dt * self.dz / cfg.time
                return
            a_r = float(geo.share_right[k])
        else:
            a_r = 1.0 if cr else 0.0
        err = (2.0 * a_r - 1.0) * ftot - float(f[1] - f[0])
        dz = self.dz + cfg.dt * (cfg.gain * err - self.dz / cfg.time)
        self.dz = min(cfg.limit, max(-cfg.limit, dz))

    def sole_z_shift(self, i: int) -> float:
        """World-z shift [m] of foot i's commanded sole: +Δz/2 for l (i = 0), -Δz/2 for r."""
        return 0.5 * self.dz if i == 0 else -0.5 * self.dz
