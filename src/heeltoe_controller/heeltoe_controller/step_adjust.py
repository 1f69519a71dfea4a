r"""Push recovery by stepping (issue #15): when to ask the planner for a moved footstep, ROS-free.

The controller runs :class:`StepMonitor` after every WALKING tick (it never changes the tick's
command).  It compares the measured capture point with the plan's, in the LIPM of
:mod:`heeltoe_controller.capture_point` (ω = √(g / z_c), z_c the planned trunk height):

    Δξ = ξ_meas - ξ_ref,   ξ = c + ċ / ω   (c: base_link x-y, the trunk state source's)

The deviation obeys Δξ̇ = ω (Δξ - Δp) (LIPM, linear): a CoP moved by Δp from the plan's ZMP.

Absorbable (the planned footsteps can take it; :func:`deviation_absorbed`), in single support
only, either of

* **ankle**: p_ref + Δξ lies in the stance sole (``margin`` inside): the CoP there holds the
  deviation (Δξ̇ = 0) and the preview law brings it back;
* **next footstep**: the deviation held at no CoP correction until the planned touchdown,
  Δξ_td = Δξ e^{ω τ} (τ: to the touchdown of the swing foot), put on the plan's capture point
  there, ξ_ref(t_td) + Δξ_td, lies in the double support after it (hull of the stance sole and
  the swing sole where it lands, ``margin`` inside).

The un-pushed walk's Δξ (a few mm of tracking error) passes the ankle test all along, so the
monitor never fires there and the walk is bit-identical with ``step_adjustment`` on.

Not absorbable: a :class:`StepRequest` -- move the **next free footstep** (the first one after
the touchdown: the splice of a plan update is a step boundary, the running swing is committed)
by the deviation predicted at the touchdown (:func:`requested_displacement`):

    d = clip(Δξ e^{ω τ}, ±max_adjustment)   per odom axis [m]

(the footstep moves with the capture point error it will meet: Englsberger 2011's step
adjustment with the plan's touchdown time kept).  The planner applies d within the leg's limits
(:mod:`heeltoe_planner.step_adjust`).  At most one request per single support (the first tick
the test fails; a later one in the same swing replaces it only when |d| grew by more than
``REQUEST_GROWTH``).  Timing is not adjusted: plan updates keep the timeline
(:mod:`heeltoe_planner.continuation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heeltoe_controller.capture_point import lipm_omega
from heeltoe_model.polygon import convex_hull, polygon_signed_distance
from heeltoe_model.robot import RobotParams

MAX_ADJUSTMENT = 0.2  # [m] default largest footstep move per axis
MAX_ADJUSTMENT_RANGE = (0.0, 0.5)  # [m] allowed values of max_adjustment
REQUEST_GROWTH = 0.03  # [m] a later request in the same swing is sent when d moved by more than this


class StepAdjustError(ValueError):
    """A step-adjustment input or setting out of its range (the message names the value and the limit)."""


@dataclass(frozen=True)
class StepAdjustConfig:
    """``enabled``: the monitor asks for moved footsteps; ``max_adjustment`` [m]: largest move per
    axis; ``margin`` [m]: how far inside the soles ξ must stay to count as absorbed."""

    enabled: bool = True
    max_adjustment: float = MAX_ADJUSTMENT
    margin: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise StepAdjustError(f"step_adjustment = {self.enabled!r} must be a bool")
        lo, hi = MAX_ADJUSTMENT_RANGE
        a = self.max_adjustment
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not (math.isfinite(a) and lo <= a <= hi):
            raise StepAdjustError(f"step_adjustment_max = {a!r} m must be in [{lo}, {hi}] m")
        m = self.margin
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not (math.isfinite(m) and 0.0 <= m <= 0.05):
            raise StepAdjustError(f"step adjustment margin = {m!r} m must be in [0, 0.05] m")


@dataclass(frozen=True)
class StepRequest:
    """A moved footstep asked for: at plan time ``t`` [s], move the first footstep after the
    touchdown at plan time ``touchdown_time`` [s] by ``displacement`` (odom x, y) [m];
    ``xi_error`` Δξ now and ``xi_error_touchdown`` Δξ e^{ωτ} (unclipped) [m]."""

    t: float
    touchdown_time: float
    displacement: np.ndarray
    xi_error: np.ndarray
    xi_error_touchdown: np.ndarray


def sole_footprint(sole_R: np.ndarray, sole_p: np.ndarray, robot: RobotParams, margin: float = 0.0) -> np.ndarray:
    """The sole rectangle (heel .. toe x ±width/2, shrunk by ``margin``) of a sole pose (R 3x3,
    p 3) projected on the ground, CCW (4, 2) [m]."""
    h, t, w = robot.heel_offset + margin, robot.toe_offset - margin, 0.5 * robot.foot_width - margin
    local = np.array([[h, -w, 0.0], [t, -w, 0.0], [t, w, 0.0], [h, w, 0.0]])
    pts = (np.asarray(sole_R, dtype=float) @ local.T).T + np.asarray(sole_p, dtype=float)
    return convex_hull(pts[:, :2])


def deviation_absorbed(dxi: np.ndarray, zmp_ref: np.ndarray, stance: np.ndarray, xi_ref_td: np.ndarray,
                       region_td: np.ndarray, omega: float, tau: float, margin: float = 0.0) -> bool:
    """The module docstring's test: ankle (p_ref + Δξ in the ``stance`` polygon) or next
    footstep (ξ_ref(t_td) + Δξ e^{ωτ} in ``region_td``), each ``margin`` [m] inside."""
    d = np.asarray(dxi, dtype=float)
    if polygon_signed_distance(stance, (np.asarray(zmp_ref, dtype=float) + d)[None, :])[0] >= margin:
        return True
    pred = np.asarray(xi_ref_td, dtype=float) + d * math.exp(omega * max(0.0, tau))
    return bool(polygon_signed_distance(region_td, pred[None, :])[0] >= margin)


def requested_displacement(dxi: np.ndarray, omega: float, tau: float, max_adjustment: float) -> np.ndarray:
    """d = clip(Δξ e^{ωτ}, ±max_adjustment) per axis [m] (module docstring)."""
    return np.clip(np.asarray(dxi, dtype=float) * math.exp(omega * max(0.0, tau)), -max_adjustment, max_adjustment)


class StepMonitor:
    """Per-tick absorb test on the controller's reference grid (module docstring).

    :meth:`update` takes the grid (``contact``, ``sole_R``, ``sole_p``, ``trunk_pos``,
    ``trunk_vel``, ``zmp``, ``dt``), the tick index k, its plan time and the measured base_link
    position and velocity (odom); returns a :class:`StepRequest` or None.  ``requests`` counts
    them, ``last`` is the newest."""

    def __init__(self, robot: RobotParams, config: StepAdjustConfig | None = None) -> None:
        self.robot = robot
        self.config = config or StepAdjustConfig()
        self.requests = 0
        self.last: StepRequest | None = None
        self._grid_id: int | None = None
        self._td_cache: dict[tuple[int, int], int | None] = {}
        self._sent: dict[int, np.ndarray] = {}  # touchdown index -> displacement sent for it

    def reset(self) -> None:
        self._grid_id = None
        self._td_cache.clear()
        self._sent.clear()

    def _touchdown(self, contact: np.ndarray, k: int, swing: int) -> int | None:
        key = (k, swing)
        if key not in self._td_cache:
            later = np.flatnonzero(contact[k + 1 :, swing])
            self._td_cache[key] = None if later.size == 0 else int(k + 1 + later[0])
        return self._td_cache[key]

    def update(self, grid: object, k: int, t: float, p_base: np.ndarray, v_base: np.ndarray) -> StepRequest | None:
        cfg = self.config
        if not cfg.enabled:
            return None
        if id(grid) != self._grid_id:  # a new plan (or a spliced update): new touchdown indices
            self._grid_id = id(grid)
            self._td_cache.clear()
        contact = grid.contact  # type: ignore[attr-defined]
        n = int(contact.shape[0])
        if not 0 <= k < n - 1:
            return None
        c = contact[k]
        if bool(c[0]) == bool(c[1]):
            return None  # double support (or flight): no swing to adjust from here
        stance = 0 if bool(c[0]) else 1
        swing = 1 - stance
        k_td = self._touchdown(contact, k, swing)
        if k_td is None:
            return None
        dt = float(grid.dt)  # type: ignore[attr-defined]
        tau = (k_td - k) * dt
        tp, tv = grid.trunk_pos, grid.trunk_vel  # type: ignore[attr-defined]
        z_c = float(tp[k, 2])
        if not z_c > 0.0:
            return None
        omega = lipm_omega(z_c)
        p = np.asarray(p_base, dtype=float)
        v = np.asarray(v_base, dtype=float)
        if not (np.all(np.isfinite(p[:2])) and np.all(np.isfinite(v[:2]))):
            return None
        xi = p[:2] + v[:2] / omega
        xi_ref = tp[k, :2] + tv[k, :2] / omega
        dxi = xi - xi_ref
        xi_ref_td = tp[k_td, :2] + tv[k_td, :2] / omega
        sR, sp = grid.sole_R, grid.sole_p  # type: ignore[attr-defined]
        st_poly = sole_footprint(sR[k, stance], sp[k, stance], self.robot)
        region = convex_hull(np.vstack((st_poly, sole_footprint(sR[k_td, swing], sp[k_td, swing], self.robot))))
        if deviation_absorbed(dxi, grid.zmp[k], st_poly, xi_ref_td, region, omega, tau, cfg.margin):  # type: ignore[attr-defined]
            return None
        d = requested_displacement(dxi, omega, tau, cfg.max_adjustment)
        prev = self._sent.get(k_td)
        if prev is not None and float(np.hypot(*d)) <= float(np.hypot(*prev)) + REQUEST_GROWTH:
            return None  # not larger than the one sent for this touchdown
        self._sent[k_td] = d
        req = StepRequest(t=float(t), touchdown_time=float(grid.t[k_td]), displacement=d, xi_error=dxi,  # type: ignore[attr-defined]
                          xi_error_touchdown=dxi * math.exp(omega * tau))
        self.requests += 1
        self.last = req
        return req


__all__ = ["MAX_ADJUSTMENT", "StepAdjustConfig", "StepAdjustError", "StepMonitor", "StepRequest",
           "deviation_absorbed", "requested_displacement", "sole_footprint"]
