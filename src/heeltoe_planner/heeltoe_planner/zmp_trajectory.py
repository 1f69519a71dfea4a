r"""The piecewise-analytic reference ZMP (thesis section 3.3): :class:`ZmpTrajectory` of :class:`ZmpSegment`.

Coordinates: ``odom``, REP-103.  Plan time t [s] as in :mod:`heeltoe_planner.gait`; inside a
segment τ = t - t0.  Each axis is a sequence of analytic pieces (built by
:func:`heeltoe_planner.zmp_interpolation.interpolate_zmp`), every one of them an instance of
one unified formula with its own constants::

    v(τ) = c0 + c1 τ + c2 τ² + cq τ²(T-τ)²  +  A cos(ω max(τ - τ_d, 0) + φ)  +  B exp(-α (τ + τ_o))

the half cosines of eq. 3.15-3.17 (c0 = O, A, ω, φ), the single-support quadratic of eq. 3.18
with the appendix-A correction δ(τ) = cq τ²(T-τ)² of eq. 3.21, the double-support cosine of eq.
3.19-3.20, the start phase's rest-then-cosine (τ_d: the time it starts moving) and the
exponential of eq. 3.22 (B, α, τ_o).  Evaluation is vectorised: one ``searchsorted`` over the
segment start times and the formula (or its first or second derivative) per axis.

API::

    ZmpTrajectory.evaluate(t) / derivative(t) / second_derivative(t) -> (N, 2)   [m, m/s, m/s²]
    ZmpTrajectory.evaluate_uncorrected(t) -> (N, 2)     without the appendix-A correction
    ZmpTrajectory.segments (x pieces, then y pieces; ZmpSegment: t0, t1, kind, axis, form,
        phase_index, params, correction, value(t), derivative(t, order)),
        .corrected_segments (indices into segments), .corrected_phases, .lateral_slope,
        .lateral_omega, .lateral_inset, .margin, .end_residual
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from heeltoe_model.walk_params import PlanningError
from heeltoe_planner.gait import Gait

# the unified formula's constants (module docstring)
_COEFFS = ("c0", "c1", "c2", "cq", "T", "A", "omega", "phi", "tau_d", "B", "alpha", "tau_o")


def _evaluate(c: Mapping[str, np.ndarray | np.float64], tau: np.ndarray, order: int, corrected: bool) -> np.ndarray:
    """The unified segment formula or its derivative ``order`` (0, 1, 2) at τ."""
    T = c["T"]
    cq = c["cq"] if corrected else 0.0
    tp = np.maximum(tau - c["tau_d"], 0.0)
    arg = c["omega"] * tp + c["phi"]
    active = tau >= c["tau_d"]
    ex = c["B"] * np.exp(-c["alpha"] * (tau + c["tau_o"]))
    if order == 0:
        q = tau * (T - tau)
        return c["c0"] + c["c1"] * tau + c["c2"] * tau**2 + cq * q * q + c["A"] * np.cos(arg) + ex
    if order == 1:
        dq = 2.0 * tau * (T - tau) * (T - 2.0 * tau)
        dcos = np.where(active, -c["A"] * c["omega"] * np.sin(arg), 0.0)
        return c["c1"] + 2.0 * c["c2"] * tau + cq * dq + dcos - c["alpha"] * ex
    if order == 2:
        ddq = 2.0 * (T * T - 6.0 * T * tau + 6.0 * tau * tau)
        ddcos = np.where(active, -c["A"] * c["omega"] ** 2 * np.cos(arg), 0.0)
        return 2.0 * c["c2"] + cq * ddq + ddcos + c["alpha"] ** 2 * ex
    raise ValueError(f"order = {order} must be 0, 1 or 2")


@dataclass(frozen=True)
class ZmpSegment:
    """One analytic piece of one ZMP axis on [t0, t1] [s] (τ = t - t0 [s]).

    kind: the phase kind ('start' | 'ss' | 'ds' | 'end'); axis: 'x' | 'y'; form: 'cosine'
    (O + A cos(ω τ + φ), eq. 3.15 / 3.18), 'quadratic' (b0 + b1 τ + b2 τ² [+ c τ²(T-τ)²],
    eq. 3.18 / 3.21), 'exponential' (A + B e^{-α (τ + τ_o)}, eq. 3.22), 'rest_cosine' (the
    start phase: constant, then a cosine from its minimum), 'constant'.  params: the formula's
    constants by the thesis' names; correction: c of δ(τ) = c τ²(T-τ)² [m/s⁴] or None.
    """

    t0: float
    t1: float
    kind: str
    axis: str
    form: str
    phase_index: int
    params: Mapping[str, float] = field(default_factory=dict)
    correction: float | None = None
    coeffs: Mapping[str, float] = field(default_factory=dict, repr=False)

    @property
    def corrected(self) -> bool:
        return self.correction is not None

    def value(self, t: np.ndarray | float, corrected: bool = True) -> np.ndarray:
        """This segment's formula at t (any t: used for one-sided limits at the ends) [m]."""
        return self.derivative(t, 0, corrected)

    def derivative(self, t: np.ndarray | float, order: int = 1, corrected: bool = True) -> np.ndarray:
        """d^order/dt^order of this segment's formula at t [m/s^order]."""
        tau = np.asarray(t, dtype=float) - self.t0
        return _evaluate({k: np.float64(v) for k, v in self.coeffs.items()}, tau, order, corrected)



def segment_coeffs(**kw: float) -> dict[str, float]:
    """The unified formula's constants: the ones given, 0 for the others (T = 1 unless given)."""
    c = {k: 0.0 for k in _COEFFS}
    c["T"] = 1.0
    for k, v in kw.items():
        if k not in c:
            raise KeyError(k)
        c[k] = float(v)
    return c


def axis_tables(
    xs: Sequence[ZmpSegment], ys: Sequence[ZmpSegment]
) -> dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]:
    """Per axis ('x', 'y') the segments' start times (K,) [s] and each constant of the unified
    formula as a (K,) array: the tables :class:`ZmpTrajectory` evaluates with."""
    tables = {}
    for axis, segs in (("x", xs), ("y", ys)):
        starts = np.array([sg.t0 for sg in segs])
        tables[axis] = (starts, {k: np.array([sg.coeffs[k] for sg in segs]) for k in _COEFFS})
    return tables


@dataclass(frozen=True, eq=False)
class ZmpTrajectory:
    """Piecewise-analytic reference ZMP of a :class:`Gait` (eq. 3.15-3.22).

    segments: all x segments in time order, then all y segments in time order;
    corrected_segments: indices into ``segments`` of the y SS quadratics that got the
    appendix-A correction; lateral_slope: s [m/s]; lateral_omega: ω3 [rad/s];
    lateral_inset: m [m]; margin [m]; end_residual: |y(duration) - y_c| [m].
    Evaluation is vectorised (one searchsorted + the unified formula per axis).
    """

    gait: Gait
    segments: Sequence[ZmpSegment]
    corrected_segments: Sequence[int]
    margin: float
    lateral_inset: float
    lateral_slope: float
    lateral_omega: float
    end_residual: float
    _tables: Mapping[str, tuple[np.ndarray, dict[str, np.ndarray]]] = field(repr=False, default_factory=dict)
    _last: dict[str, tuple[np.ndarray, np.ndarray]] = field(repr=False, default_factory=dict)  # the last evaluate()

    @property
    def x_segments(self) -> list[ZmpSegment]:
        return [s for s in self.segments if s.axis == "x"]

    @property
    def y_segments(self) -> list[ZmpSegment]:
        return [s for s in self.segments if s.axis == "y"]

    @property
    def corrected_phases(self) -> list[int]:
        """Phase indices (into ``gait.phases``) of the corrected single supports."""
        return [self.segments[i].phase_index for i in self.corrected_segments]

    def _axis(self, axis: str, t: np.ndarray, order: int, corrected: bool) -> np.ndarray:
        starts, table = self._tables[axis]
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
        c = {k: v[idx] for k, v in table.items()}
        return _evaluate(c, t - starts[idx], order, corrected)

    def _eval(self, t: np.ndarray | float, order: int, corrected: bool) -> np.ndarray:
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        tol = 1e-9
        if t_arr.size and (t_arr.min() < -tol or t_arr.max() > self.gait.duration + tol):
            raise PlanningError(f"t in [{t_arr.min()}, {t_arr.max()}] s is outside the plan [0, {self.gait.duration}] s")
        return np.column_stack((self._axis("x", t_arr, order, corrected), self._axis("y", t_arr, order, corrected)))

    def evaluate(self, t: np.ndarray | float) -> np.ndarray:
        """ZMP (x, y) in odom at times t (N,) -> (N, 2) [m].  The last answer for a sample array is
        kept: the planner asks for the same grid twice (the containment check, the plan)."""
        if isinstance(t, np.ndarray) and t.ndim == 1 and t.dtype == float:
            hit = self._last.get("t_zmp")  # one item: replaced atomically (planner threads)
            if hit is not None and hit[0].shape == t.shape and np.array_equal(hit[0], t):
                return hit[1].copy()
            zmp = self._eval(t, 0, True)
            self._last["t_zmp"] = (t.copy(), zmp.copy())
            return zmp
        return self._eval(t, 0, True)

    def derivative(self, t: np.ndarray | float) -> np.ndarray:
        """d/dt of :meth:`evaluate` -> (N, 2) [m/s] (continuous everywhere)."""
        return self._eval(t, 1, True)

    def second_derivative(self, t: np.ndarray | float) -> np.ndarray:
        """d²/dt² of :meth:`evaluate` -> (N, 2) [m/s²] (piecewise; jumps at phase boundaries)."""
        return self._eval(t, 2, True)

    def evaluate_uncorrected(self, t: np.ndarray | float) -> np.ndarray:
        """As :meth:`evaluate` without the appendix-A correction δ(t) (thesis fig. 7.3a / 7.4a)."""
        return self._eval(t, 0, False)

