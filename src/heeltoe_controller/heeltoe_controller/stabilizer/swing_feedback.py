"""Swing foot feedback (beyond the thesis): the swing sole is placed at its planned pose in
``odom`` through the MEASURED trunk pose (R_b, p_b at t_k), not through the planned one:

    p_sole^base = R_bᵀ (p_sole^odom - p_b),   R_sole^base = R_bᵀ R_sole^odom.

The stance foot's ground contact is compliant: under the rolling load the trunk tilts by a few
tenths of a degree and sinks by tenths of a millimetre in single support, which puts the swing
heel millimetres low, so that it strikes early and carries load the plan does not expect.

The feedback acts while foot i is in swing (its planned lowest edge higher than
``SWING_TOLERANCE``, :mod:`heeltoe_controller.stabilizer.contact_geometry`).  Then its offset
against the base-relative target, Δp_i (position) and the small-angle rotation vector r_i of
ΔR = R_new R_targetᵀ, is frozen and fades out over T = ``fade_time`` along a smoothstep,

    w ← max(0, w - Δt / T),   s(w) = w² (3 - 2 w),
    p = p_target + s(w) Δp_i,   R = exp([s(w) r_i]×) R_target,

so the command stays continuous and has no velocity step at either end of the fade.  (Why the
tolerance is 0.3 mm and not the grid's 2 mm, and what it did to the walk: docs/experiments.md.)

Rate-limited fade (``max_rate`` ω_f [rad/s], 0: off; issue #15, push recovery): the fade of foot
i takes

    T_i = max(T, |r_i,xy| / ω_f)      (r_i,xy: the tilt part of r_i, its base_link x and y)

so a large frozen tilt -- a foot that landed under a trunk tilted by a push -- is undone at
most at ω_f on average instead of within T.  The yaw part does not count: a 4 deg yaw
correction after a 37.5 N s backward push, faded in 0.42 s instead of 0.4 s, tipped that
(chaotic, near its limit) walk into a fall.  Measured (in process, table 7.1, 4 steps, pushed
forward at mid SS_2): a 25 N s push tilts the robot ~8 deg forward about the stance toe, the swing
foot lands under the tilted trunk with r = 8.0 deg, Δp = 62 mm frozen, and the 0.4 s fade snaps
the robot upright so fast that it tips on backwards over the new stance heel (falls 1.1 s after
the push); the un-pushed 12-step walk freezes at most 0.8 deg, 7.5 mm, so with ω_f >= 2 deg/s
T_i = T at every touchdown there (bit-identical).

Outward roll (issue #15, lateral pushes): foot i's frozen roll r_i,x that tilts the trunk over
the foot's own outer side, σ_i r_i,x > 0 (σ = +1 left foot 0, -1 right foot 1), fades at most at
``ROLL_RATE_SCALE`` ω_f:

    T_i = max(T, |r_i,xy| / ω_f, σ_i r_i,x / (ROLL_RATE_SCALE ω_f)).

Measured (in process, as above, pushed 22.5 N s to the left, towards the swing foot): the left
foot lands with r_x = +6.2 deg; undone in 0.63 s the robot rolls -8 -> +15 deg and falls over
the right side while the right foot swings; in 1.24 s it walks on.  An inward roll (a push
towards the stance side: -6.8 deg after 27.5 N s to the right) keeps the tilt rule: fading it at
the lower rate made every right push of 25-32.5 N s fall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heeltoe_controller.stabilizer.contact_geometry import ContactGeometry
from heeltoe_controller.stabilizer.limits import check_range
from heeltoe_model.rotations import rotate

ROLL_RATE_SCALE = 0.5  # the roll part of a frozen rotation fades at most at this fraction of ω_f (issue #15, lateral pushes)


@dataclass(frozen=True)
class SwingFeedbackConfig:
    enabled: bool = False
    fade_time: float = 0.1  # T [s]
    dt: float = 0.005  # Δt [s], the control period
    max_rate: float = 0.0  # ω_f [rad/s] largest mean rate of the rotation fade (0: off, the fade takes T)

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"swing foot feedback: enabled = {self.enabled!r} must be a bool")
        check_range("swing foot feedback", "fade_time", self.fade_time, 0.0, positive=True)
        check_range("swing foot feedback", "dt", self.dt, 0.0, positive=True)
        check_range("swing foot feedback", "max_rate", self.max_rate, 0.0)

    def rate_time(self, rotation: np.ndarray, foot: int | None = None) -> float:
        """|r_i,xy| / ω_f [s] of a frozen rotation vector r_i (its tilt part), or, for ``foot`` i
        (0 left, 1 right) whose roll tilts the trunk over its own outer side (σ_i r_i,x > 0, σ = +1
        left, -1 right), max(that, σ_i r_i,x / (ROLL_RATE_SCALE ω_f)) (module docstring); 0 when off."""
        if self.max_rate <= 0.0:
            return 0.0
        r = np.asarray(rotation, dtype=float)
        tilt = math.hypot(float(r[0]), float(r[1]))
        if foot is not None:
            outward = float(r[0]) if foot == 0 else -float(r[0])
            tilt = max(tilt, outward / ROLL_RATE_SCALE)
        return tilt / self.max_rate

    def fade_duration(self, rotation: np.ndarray, foot: int | None = None) -> float:
        """T_i = max(T, :meth:`rate_time`) [s] (module docstring); T when off."""
        return max(self.fade_time, self.rate_time(rotation, foot))


class SwingFootFeedback:
    """State per foot (l, r): the frozen offsets Δp_i [m] and r_i [rad] and the fade weight w_i."""

    def __init__(self, config: SwingFeedbackConfig | None = None) -> None:
        self.config = config or SwingFeedbackConfig()
        self.geometry: ContactGeometry | None = None
        self.reset()

    def prepare(self, config: SwingFeedbackConfig, geometry: ContactGeometry | None) -> None:
        """Take a new config and plan (between ticks); the offsets carry over."""
        self.config = config
        self.geometry = geometry

    def reset(self) -> None:
        self.offset = [np.zeros(3), np.zeros(3)]  # Δp_i in base_link [m]
        self.rotation = [np.zeros(3), np.zeros(3)]  # r_i [rad]
        self.weight = np.zeros(2)  # w_i [-]
        self.rate_time = [0.0, 0.0]  # |r_i| / ω_f [s] of the running fades (0: the fade takes T)

    def sole_target(
        self,
        i: int,
        k1: int,
        target: tuple[float, float, float] | np.ndarray,
        R: np.ndarray,
        base_pose: tuple[np.ndarray, np.ndarray],
    ) -> tuple[tuple[float, float, float] | np.ndarray, np.ndarray]:
        """Foot i's commanded sole at grid tick ``k1`` (``target``, ``R`` in base_link) with the
        feedback, from the measured base pose ``base_pose`` = (R_b, p_b) in odom."""
        geo = self.geometry
        if not self.config.enabled or geo is None:
            return target, R
        g = geo.grid
        if bool(geo.in_swing[k1, i]):
            Rb, pb = base_pose
            t_new = Rb.T @ (g.sole_p[k1, i] - pb)
            R_new = Rb.T @ g.sole_R[k1, i]
            dR = R_new @ R.T
            self.offset[i] = t_new - np.asarray(target)
            (_, d01, d02), (d10, _, d12), (d20, d21, _) = dR.tolist()
            self.rotation[i] = 0.5 * np.array([d21 - d12, d02 - d20, d10 - d01])
            self.weight[i] = 1.0
            self.rate_time[i] = self.config.rate_time(self.rotation[i], i)
            return t_new, R_new
        w = self.weight[i]
        if w <= 0.0:
            return target, R
        T = self.config.fade_time
        if self.rate_time[i] > T:
            T = self.rate_time[i]  # T_i = max(T, |r_i| / ω_f): T itself (bit for bit) unless the rotation is large
        w = max(0.0, w - self.config.dt / T)
        self.weight[i] = w
        s = w * w * (3.0 - 2.0 * w)  # smoothstep: no velocity step at either end of the fade
        return np.asarray(target) + s * self.offset[i], rotate(s * self.rotation[i], R)
