"""Ankle damping control (after Kajita et al. 2010; beyond the thesis), pitch and roll.

Each foot i in planned contact (not in swing) and loaded (F_z,i > ``contact_force``) turns its
commanded sole about its y axis through its CoP target by θ_i and about its x axis through the
sole origin by φ_i:

    dθ_i/dt = -F_z,i (s_i - s_d,i) / D   - θ_i / T_a,   |θ_i| <= ``ANKLE_LIMIT``
    dφ_i/dt = +F_z,i (t_i - t_d,i) / D_r - φ_i / T_a,   |φ_i| <= ``ANKLE_LIMIT``

(explicit Euler, one step Δt per tick; an unloaded foot only leaks).  s_i, t_i [m]: the foot's
measured CoP (ankle F/T sensor) along its x and y axes from the ankle (:func:`cop_in_foot_axes`);
s_d,i, t_d,i [m]: its CoP targets (:func:`heeltoe_controller.stabilizer.contact_geometry.cop_targets`);
D = ``pitch_damping``, D_r = ``roll_damping`` [N m s/rad] (0: that axis off), T_a = ``time`` [s].
A CoP ahead of its target (a forefoot slapping down before the planned foot-flat, a front foot
loaded ahead of the reference) turns the toe up, one to the left of it raises the left edge.
The joints are position-stiff, so a foot's moment is set by tenths of a millimetre of contact
deflection; this gives the ankle a compliance of 1/D per second instead.  It matters most on the
heel and toe edges of double support, where a foot rests on two corners and a roll error of
0.1 deg puts the load on one of them.  Too little damping oscillates (in PyBullet at table 7.1:
roll D_r = 200, pitch D = 300; ``config/controller.yaml`` has the tuned values, the sweep is in
docs/experiments.md).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from heeltoe_controller.stabilizer.contact_geometry import ContactGeometry
from heeltoe_controller.stabilizer.limits import check_range
from heeltoe_msgs_py.contract import SIDES

ANKLE_LIMIT = 0.05  # [rad] |θ|, |φ| of the ankle damping control


@dataclass(frozen=True)
class AnkleDampingConfig:
    pitch_damping: float = 0.0  # D [N m s/rad] (0: off)
    roll_damping: float = 0.0  # D_r [N m s/rad] (0: off)
    time: float = 0.5  # T_a [s], the leak of θ and φ
    contact_force: float = 20.0  # [N] a foot above this F_z is loaded
    dt: float = 0.005  # Δt [s], the control period

    def __post_init__(self) -> None:
        check_range("ankle damping", "pitch_damping", self.pitch_damping, 0.0)
        check_range("ankle damping", "roll_damping", self.roll_damping, 0.0)
        check_range("ankle damping", "time", self.time, 0.0, positive=True)
        check_range("ankle damping", "contact_force", self.contact_force, 0.0)
        check_range("ankle damping", "dt", self.dt, 0.0, positive=True)

    @property
    def enabled(self) -> bool:
        return self.pitch_damping > 0.0 or self.roll_damping > 0.0


def cop_in_foot_axes(cop: np.ndarray | None, R_ankle: np.ndarray, p_ankle: np.ndarray) -> tuple[float, float]:
    """(s, t) [m]: a foot's measured CoP ``cop`` (odom) from its ankle ``p_ankle`` along the
    horizontal projections of the foot's x and y axes (columns of ``R_ankle``); (nan, nan) for
    None (the foot is not loaded)."""
    if cop is None:
        return math.nan, math.nan
    dx, dy = float(cop[0] - p_ankle[0]), float(cop[1] - p_ankle[1])
    (r00, r01, _), (r10, r11, _) = R_ankle[:2].tolist()  # Python floats: the same arithmetic, cheaper
    nx = max(1e-9, math.hypot(r00, r10))
    ny = max(1e-9, math.hypot(r01, r11))
    return (dx * r00 + dy * r10) / nx, (dx * r01 + dy * r11) / ny


class AnkleDamping:
    """State per foot (l, r): pitch θ_i (:attr:`pitch`) and roll φ_i (:attr:`roll`) [rad]."""

    def __init__(self, config: AnkleDampingConfig | None = None) -> None:
        self.config = config or AnkleDampingConfig()
        self.geometry: ContactGeometry | None = None
        self.pitch = np.zeros(2)
        self.roll = np.zeros(2)

    def prepare(self, config: AnkleDampingConfig, geometry: ContactGeometry | None) -> None:
        """Take a new config and plan (between ticks); θ and φ carry over."""
        self.config = config
        self.geometry = geometry

    def reset(self) -> None:
        self.pitch = np.zeros(2)
        self.roll = np.zeros(2)

    def update(
        self,
        k: int,
        fz: np.ndarray,
        cop: Mapping[str, np.ndarray],
        ankle_poses: Mapping[str, tuple[np.ndarray, np.ndarray]],
    ) -> None:
        """One step at grid tick ``k``: ``fz`` (l, r) [N], ``cop`` the measured CoP per loaded foot
        (odom, by side prefix), ``ankle_poses`` each ankle's measured (R, p) in odom."""
        cfg, geo = self.config, self.geometry
        if not cfg.enabled or geo is None:
            return
        swing = geo.in_swing[k].tolist()
        fzs = fz.tolist() if isinstance(fz, np.ndarray) else [float(f) for f in fz]
        for i, side in enumerate(SIDES):
            s, t = cop_in_foot_axes(cop.get(side), *ankle_poses[side])
            f = fzs[i]
            loaded = not swing[i] and f > cfg.contact_force
            if cfg.pitch_damping > 0.0:
                th = float(self.pitch[i])
                if loaded and math.isfinite(s):
                    th -= cfg.dt * f * (s - float(geo.cop_s[k, i])) / cfg.pitch_damping
                th -= cfg.dt * th / cfg.time
                self.pitch[i] = min(ANKLE_LIMIT, max(-ANKLE_LIMIT, th))
            if cfg.roll_damping > 0.0:
                ph = float(self.roll[i])
                if loaded and math.isfinite(t):
                    ph += cfg.dt * f * (t - float(geo.cop_t[k, i])) / cfg.roll_damping
                ph -= cfg.dt * ph / cfg.time
                self.roll[i] = min(ANKLE_LIMIT, max(-ANKLE_LIMIT, ph))

    def turn_sole(
        self, i: int, k1: int, target: tuple[float, float, float] | np.ndarray, R: np.ndarray
    ) -> tuple[tuple[float, float, float] | np.ndarray, np.ndarray]:
        """Foot i's commanded sole (position ``target``, orientation ``R``, in base_link) turned by
        θ_i about its y axis through its CoP target s_d,i[k1] (the CoP target point stays), then by
        φ_i about its own x axis through its origin."""
        th = float(self.pitch[i])
        if th != 0.0 and self.geometry is not None:
            c, sn = math.cos(th), math.sin(th)
            Ry = np.array([[c, 0.0, sn], [0.0, 1.0, 0.0], [-sn, 0.0, c]])
            sd = float(self.geometry.cop_s[k1, i])
            # R (s_d, 0, 0) is R's first column times s_d (the other two products are exact zeros)
            pc = R[:, 0] * sd  # CoP target relative to the sole origin, in base axes
            R_new = R @ Ry
            target = np.asarray(target) + pc - R_new[:, 0] * sd
            R = R_new
        ph = float(self.roll[i])
        if ph != 0.0:
            c, sn = math.cos(ph), math.sin(ph)
            R = R @ np.array([[1.0, 0.0, 0.0], [0.0, c, -sn], [0.0, sn, c]])
        return target, R
