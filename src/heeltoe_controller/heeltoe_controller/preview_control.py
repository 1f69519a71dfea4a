"""ZMP preview control of the trunk (thesis ch. 5, eq. 5.3-5.20; Katayama 1985, Kajita 2003).

Everything here is per axis: x and y decouple (eq. 5.9 is block diagonal and D in eq. 5.10 has
no cross terms), so one 3-state axis is solved and its gains serve both.

1. Three-mass ZMP (eq. 2.3-2.4)
-------------------------------
Masses m_i at p_i = (x_i, y_i, z_i) with accelerations p̈_i::

    x_zmp = Σ m_i ((z̈_i + g) x_i - z_i ẍ_i) / Σ m_i (z̈_i + g)                       (2.3)

The three masses are the trunk m_base = M - 2 m_leg at base_link (+ trunk_com_offset) and one
m_leg at each foot's centre (the thesis' "centre of foot", eq. 2.7 = the ankle / sole point).
:func:`three_mass_zmp` evaluates (2.3)/(2.4) exactly, denominator included (without it the
formula is not translation invariant once the swing foot accelerates vertically).

2. Output model D, E, F[k] (eq. 5.3-5.4, 5.10) -- derivation and the thesis' typos
-------------------------------------------------------------------------------------
The controller moves the trunk by a correction δ and commands the feet, through leg IK, to their
*planned poses in odom*.  A trunk displacement therefore moves only the trunk mass; the ZMP's
sensitivity to the trunk state X = (x_base, ẋ_base, ẍ_base) is, from (2.3) with the trunk at a
constant height h (z̈_base = 0) and the denominator at its nominal value M g::

    ∂p_x/∂x_base = m_base / M,   ∂p_x/∂ẋ_base = 0,   ∂p_x/∂ẍ_base = -m_base h / (M g)

so ``D = [m_base/M, 0, -m_base h/(M g)]`` (one row per axis, the same for y), and everything
the reference fixes goes into the known, time-varying offset::

    E    = (m_base / M) · trunk_com_offset_xy                                           (5.4)
    F[k] = p_3m(reference)[k] - D X_ref[k] - E                                          (5.10)

i.e. ``p = D X + E + F[k]`` is exact on the reference (``X = X_ref``) and linear in the
correction.  With the denominator M g and z_base = h, F reduces to the thesis' feet terms::

    F_x[k] = Σ_{f ∈ sup, sw} (m_leg / M) ((1 + z̈_f/g) x_f - z_f ẍ_f / g),   x_f = x_base + x_f^base

The thesis (5.3)/(5.4) instead substitutes x_f = x_base + x_f^base and moves the feet's x_base
dependence into D: ``D_thesis = [(m_base + 2 m_leg)/M, 0, -E_z/g]``, E_z = (m_base h + m_leg z_e)/M
(z_e: the swing foot height; the support foot at z = 0 has no z ẍ term).  That is the model of a
robot whose feet move *with* the trunk (pattern generation with feet fixed relative to the
body), not of a stance foot on the ground; it over-predicts the ZMP response to a trunk
correction by M / m_base = 1.67.  It is available as ``output_row(..., feet_follow_trunk=True)``
and, like ours, exact on the reference.  Typos in (5.1)-(5.4): (5.1) names the support mass
p_1, (5.2) p_2; (5.4)'s p_y acceleration term reads ``-E_z/g ẍ_sw`` (must be
``-E_z/g ÿ_base`` plus the swing term ``-(m_leg z_e/(M g)) ÿ_sw``), (5.4)'s p_x reads ``ẍ_sup``
where (5.3) has ``ẍ_sw`` (the support foot does not accelerate: it is ẍ_sw), (5.3)'s p_y lacks
the swing term altogether and (5.4)'s p_y drops E_y, (5.3) writes m_body and m_base for the same
trunk mass, and E_z is a constant only if z_e is (the swing height is not; we keep the exact
value in F).

3. Error system (eq. 5.11-5.14)
-------------------------------
Per axis: X[k+1] = A X[k] + B u[k] with u the trunk jerk (5.5, 5.9).  With the thesis' shifted
reference ``r[k] = p_ref[k] - E - F[k]`` (5.11, "p_base^ref") the ZMP error is
``e[k] = p[k] - p_ref[k] = D X[k] - r[k]``.  Katayama's augmented state
x̃[k] = [e[k]; ΔX[k]], ΔX[k] = X[k] - X[k-1], Δu[k] = u[k] - u[k-1] (5.12) obeys::

    x̃[k+1] = Φ x̃[k] + Γ Δu[k] - Ĩ Δr[k+1],   Φ = [[1, D A], [0, A]],  Γ = [[D B], [B]],  Ĩ = [1,0,0,0]ᵀ
                                                                                          (5.13-5.14)
4. Cost and gains (eq. 5.15-5.17) -- derivation and typos
---------------------------------------------------------
``J = Σ_{i ≥ k} x̃ᵀ[i] Q̃ x̃[i] + R Δu²[i]`` with Q̃ = diag(zmp_weight, 0, 0, 0) (the thesis calls
Q_b 3×3; per axis it is 4×4, diag{1,1,0..0} for both axes at once) and R = jerk_weight (5.15).
With P the stabilising solution of the DARE (5.18), the value function x̃ᵀPx̃ + 2 x̃ᵀ s[k]
gives, by completing the square with the known future disturbance -Ĩ Δr[k+j+1]::

    Δu[k] = -K x̃[k] + Σ_{j=1}^{N} G[j] Δr[k+j]
    K     = (R + ΓᵀPΓ)⁻¹ ΓᵀPΦ = [K_s, K_x]                                                (5.17)
    G[j]  = (R + ΓᵀPΓ)⁻¹ Γᵀ (A_cᵀ)^{j-1} P Ĩ,   A_c = Φ - Γ K                              (5.17)

and summing Δu from rest at X[-1] = X_0, u[-1] = 0::

    u[k] = -K_s Σ_{i=0}^{k} e[i] - K_x (X[k] - X_0) + Σ_{j=1}^{N} G[j] (r[k+j] - r[j-1])      (5.16)

The thesis' (and Kajita's) absolute form drops ``X_0`` and the constant ``Σ_j G[j] r[j-1]``,
i.e. it assumes X_0 = 0 and r = 0 over the first N samples; otherwise the dropped constant is
a constant jerk bias at start.  :class:`PreviewLaw` therefore runs the incremental form.

Typos in the thesis: (5.16) has ``+K_sb Σ e`` (with e = p - p_ref it must be ``-K_s``), sums e
to ∞ (causal: to k); (5.17) G has ``(Φ + Γ K)`` (closed loop: Φ - Γ K), ends in ``Sᵀ Γ`` (the
error-injection column: P Ĩ) and carries a leading minus *and* a ``+Σ G r`` in (5.16) (Kajita
writes ``G_p = -(…)`` with ``u = … - Σ G_p r``; one sign only).  A check: G[1] = K_s, since
ΦĨ = Ĩ.  N = round(preview_time / Δt).

5. Riccati by eigenvectors (eq. 5.19-5.20) -- derivation and typos
------------------------------------------------------------------
The LQ costate λ[k] = P x̃[k] satisfies λ[k] = Q̃ x̃[k] + Φᵀ λ[k+1] and
x̃[k+1] = Φ x̃[k] - ΓR⁻¹Γᵀ λ[k+1].  Solving for step k in terms of k+1::

    [x̃[k]; λ[k]] = O [x̃[k+1]; λ[k+1]],   O = [[Φ⁻¹, Φ⁻¹ΓR⁻¹Γᵀ], [Q̃Φ⁻¹, Φᵀ + Q̃Φ⁻¹ΓR⁻¹Γᵀ]]

which is the thesis' (5.19) with H_b = R.  O maps *backwards* in time: on the optimal
trajectory x̃[k+1] = A_c x̃[k], so O [I; P] = [I; P] A_c⁻¹ and the subspace [I; P] belongs to the
eigenvalues of A_c⁻¹, i.e. those of O **outside** the unit circle (O is symplectic; its
eigenvalues pair as μ, 1/μ).  With V = [V11 V12; V21 V22] holding those eigenvectors in its first
block column, ``P = V21 V11⁻¹`` (5.20).  Taking the stable eigenvalues of O (as one would for the
forward map O⁻¹) yields the anti-stabilising solution (negative definite, tested).  Typos: (5.19)
names the matrix H then O, "W is composed of eigenvectors" means V, and D (the eigenvalue
matrix) clashes with the output matrix D; (5.18) writes Φ_k for the constant Φ.

Accuracy: the ZMP output of the cart has the non-minimum-phase zero z = e^{+ωΔt}, ω = √(g/h),
so O carries the pair e^{±ωΔt} on both sides of the unit circle, only ~2ωΔt apart: the stable and
unstable eigenvectors become nearly parallel as Δt shrinks and κ(V11) grows (~1e5 at 200 Hz,
~1e7 at 1 kHz).  Measured against ``scipy.linalg.solve_discrete_are`` (ordered QZ, residual
~1e-12): <= 5e-9 relative up to 200 Hz, ~5e-8 at 400 Hz, ~1e-6 at 1 kHz (tests pin the first
and the last).  The controller therefore uses the DARE; the eigenvector method is the thesis'
cross-check (``method="eigen"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from heeltoe_model.robot import GRAVITY, RobotParams

RICCATI_METHODS = ("dare", "eigen")


class PreviewControlError(ValueError):
    """Preview-control synthesis got a value it cannot use (the message names it and the limit)."""


# ---------------------------------------------------------------------------------------------
# three-mass model
# ---------------------------------------------------------------------------------------------
def three_mass_zmp(
    m_trunk: float,
    m_foot: float,
    p_trunk: np.ndarray,
    a_trunk: np.ndarray,
    p_feet: np.ndarray,
    a_feet: np.ndarray,
    g: float = GRAVITY,
) -> np.ndarray:
    """ZMP (x, y) [m] of the three-mass model, eq. (2.3)-(2.4), on the ground plane z = 0.

    ``p_trunk``, ``a_trunk``: (..., 3) trunk mass position [m] / acceleration [m/s²];
    ``p_feet``, ``a_feet``: (..., 2, 3) the two foot masses (left, right).  Returns (..., 2).
    """
    p_trunk = np.asarray(p_trunk, dtype=float)
    a_trunk = np.asarray(a_trunk, dtype=float)
    p_feet = np.asarray(p_feet, dtype=float)
    a_feet = np.asarray(a_feet, dtype=float)
    wt = m_trunk * (a_trunk[..., 2] + g)  # m_i (z̈_i + g)
    wf = m_foot * (a_feet[..., 2] + g)  # (..., 2)
    den = wt + wf.sum(axis=-1)
    num = (
        wt[..., None] * p_trunk[..., :2]
        - m_trunk * p_trunk[..., 2:3] * a_trunk[..., :2]
        + (wf[..., None] * p_feet[..., :2] - m_foot * p_feet[..., 2:3] * a_feet[..., :2]).sum(axis=-2)
    )
    return num / den[..., None]


def output_row(
    robot: RobotParams, trunk_height: float, *, feet_follow_trunk: bool = False, swing_height: float = 0.0
) -> np.ndarray:
    """One axis' row of D (eq. 5.10): ZMP sensitivity to (c, ċ, c̈) of the trunk [-, s, s²].

    Default (feet held at their planned odom poses, the controller's case):
    ``[m_base/M, 0, -m_base h/(M g)]``.  ``feet_follow_trunk=True``: the thesis' literal
    ``[(m_base + 2 m_leg)/M, 0, -(m_base h + m_leg z_e)/(M g)]`` with z_e = ``swing_height``.
    See the module docstring, section 2.
    """
    if not (math.isfinite(trunk_height) and trunk_height > 0.0):
        raise PreviewControlError(f"trunk_height = {trunk_height} m must be a finite number > 0")
    m_b, m_leg, M = robot.trunk_mass, robot.leg_mass, robot.total_mass
    if feet_follow_trunk:
        e_z = (m_b * trunk_height + m_leg * swing_height) / M
        return np.array([(m_b + 2.0 * m_leg) / M, 0.0, -e_z / GRAVITY])
    return np.array([m_b / M, 0.0, -m_b * trunk_height / (M * GRAVITY)])


def offset_e(robot: RobotParams) -> np.ndarray:
    """E = (m_base / M) · (trunk COM offset in x, y) [m], eq. (5.4)/(5.10) (upright trunk)."""
    off = np.asarray(robot.trunk_com_offset[:2], dtype=float)
    return robot.trunk_mass / robot.total_mass * off


# ---------------------------------------------------------------------------------------------
# discrete systems
# ---------------------------------------------------------------------------------------------
def cart_matrices(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """A (3×3), B (3,) of one axis, eq. (5.9): jerk-input triple integrator over Δt [s]."""
    if not (math.isfinite(dt) and dt > 0.0):
        raise PreviewControlError(f"dt = {dt} s must be a finite number > 0")
    A = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([dt**3 / 6.0, 0.5 * dt * dt, dt])
    return A, B


def error_system(A: np.ndarray, B: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Φ (4×4), Γ (4×1) of the augmented error system, eq. (5.13)-(5.14)."""
    Phi = np.zeros((4, 4))
    Phi[0, 0] = 1.0
    Phi[0, 1:] = d @ A
    Phi[1:, 1:] = A
    Gamma = np.zeros((4, 1))
    Gamma[0, 0] = d @ B
    Gamma[1:, 0] = B
    return Phi, Gamma


def solve_riccati_dare(Phi: np.ndarray, Gamma: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Stabilising solution P of the DARE (5.18) by ``scipy.linalg.solve_discrete_are``."""
    return np.asarray(scipy.linalg.solve_discrete_are(Phi, Gamma, Q, R))


def symplectic_matrix(Phi: np.ndarray, Gamma: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """O of eq. (5.19): the backward Hamiltonian map [x̃[k]; λ[k]] = O [x̃[k+1]; λ[k+1]]."""
    Phi_inv = np.linalg.inv(Phi)
    GRG = Gamma @ np.linalg.solve(R, Gamma.T)
    return np.block([[Phi_inv, Phi_inv @ GRG], [Q @ Phi_inv, Phi.T + Q @ Phi_inv @ GRG]])


def solve_riccati_eigen(
    Phi: np.ndarray, Gamma: np.ndarray, Q: np.ndarray, R: np.ndarray, *, take: str = "unstable"
) -> np.ndarray:
    """P by the eigenvector method, eq. (5.19)-(5.20): P = V21 V11⁻¹.

    ``take="unstable"`` (correct for the backward map O, module docstring section 5) uses the
    eigenvectors of the eigenvalues with |μ| > 1; ``take="stable"`` is the literal reading and
    returns the anti-stabilising solution (kept to demonstrate the typo).
    """
    n = Phi.shape[0]
    w, V = scipy.linalg.eig(symplectic_matrix(Phi, Gamma, Q, R))
    sel = np.abs(w) > 1.0 if take == "unstable" else np.abs(w) < 1.0
    if int(sel.sum()) != n:
        raise PreviewControlError(
            f"the symplectic matrix has {int(sel.sum())} eigenvalues {'outside' if take == 'unstable' else 'inside'} "
            f"the unit circle, expected {n} (eigenvalues on the circle: the problem is not stabilisable/detectable)"
        )
    V11, V21 = V[:n, sel], V[n:, sel]
    P = np.real(np.linalg.solve(V11.T, V21.T).T)  # V21 V11⁻¹
    return 0.5 * (P + P.T)


# ---------------------------------------------------------------------------------------------
# gains
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PreviewGains:
    """Gains of one axis (used for both), eq. (5.16)-(5.17), and the data they came from."""

    dt: float  # Δt [s]
    d: np.ndarray  # (3,) output row D
    zmp_weight: float  # Q
    jerk_weight: float  # R
    K_s: float  # integral gain [m/s³ per (m·tick)]
    K_x: np.ndarray  # (3,) state gain
    G: np.ndarray  # (N,) preview gains G[1..N]
    P: np.ndarray  # (4, 4) Riccati solution
    Phi: np.ndarray = field(repr=False)
    Gamma: np.ndarray = field(repr=False)
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)

    @property
    def preview_steps(self) -> int:
        return int(self.G.size)

    @property
    def K(self) -> np.ndarray:
        """[K_s, K_x] (4,)."""
        return np.concatenate(([self.K_s], self.K_x))

    @property
    def closed_loop(self) -> np.ndarray:
        """A_c = Φ - Γ K (4×4)."""
        return self.Phi - self.Gamma @ self.K[None, :]


def gain_synthesis(
    dt: float,
    preview_steps: int,
    d: np.ndarray,
    zmp_weight: float,
    jerk_weight: float,
    method: str = "dare",
) -> PreviewGains:
    """K_s, K_x and G[1..N] for one axis (eq. 5.13-5.20); ``method``: 'dare' | 'eigen'."""
    if method not in RICCATI_METHODS:
        raise PreviewControlError(f"method = {method!r} must be one of {RICCATI_METHODS}")
    if int(preview_steps) != preview_steps or preview_steps < 1:
        raise PreviewControlError(f"preview_steps = {preview_steps} must be an integer >= 1")
    for name, value in (("zmp_weight", zmp_weight), ("jerk_weight", jerk_weight)):
        if not (math.isfinite(value) and value > 0.0):
            raise PreviewControlError(f"{name} = {value} must be a finite number > 0")
    d = np.asarray(d, dtype=float)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or d[0] == 0.0:
        raise PreviewControlError(f"output row d = {d} must be 3 finite numbers with d[0] != 0")
    A, B = cart_matrices(dt)
    Phi, Gamma = error_system(A, B, d)
    Q = np.zeros((4, 4))
    Q[0, 0] = zmp_weight
    R = np.array([[jerk_weight]])
    P = solve_riccati_dare(Phi, Gamma, Q, R) if method == "dare" else solve_riccati_eigen(Phi, Gamma, Q, R)
    gpg = Gamma.T @ P
    scale = 1.0 / (jerk_weight + float((gpg @ Gamma)[0, 0]))
    K = scale * (gpg @ Phi)[0]
    Ac_T = (Phi - Gamma @ K[None, :]).T
    v = P[:, 0].copy()  # P Ĩ
    g_row = scale * Gamma[:, 0]
    G = np.empty(int(preview_steps))
    for j in range(int(preview_steps)):  # G[j+1] = scale Γᵀ (A_cᵀ)^j P Ĩ
        G[j] = g_row @ v
        v = Ac_T @ v
    return PreviewGains(
        dt=float(dt),
        d=d.copy(),
        zmp_weight=float(zmp_weight),
        jerk_weight=float(jerk_weight),
        K_s=float(K[0]),
        K_x=K[1:].copy(),
        G=G,
        P=P,
        Phi=Phi,
        Gamma=Gamma,
        A=A,
        B=B,
    )


# ---------------------------------------------------------------------------------------------
# the control law
# ---------------------------------------------------------------------------------------------
class PreviewLaw:
    """State and step of the preview law for both axes at once, in Katayama's incremental form.

    ``Δu[k] = -K_s e[k] - K_x ΔX[k] + Σ_{j=1}^{N} G[j] Δr[k+j]``, ``u[k] = u[k-1] + Δu[k]``,
    ``X[k+1] = A X[k] + B u[k]``.  Summed from rest this is eq. (5.16) *plus* the constant
    ``-Σ_j G[j] r[j-1]`` (the absolute form silently assumes r = 0 over the first N samples;
    when the reference moves at once -- a walk starting with its ZMP shift -- dropping it is a
    constant jerk bias).  The incremental form needs no such constant, and swapping gains
    mid-walk is bumpless (u carries over).

    State: ``X`` (3, 2) = (position, velocity, acceleration) × (x, y), ``X_prev`` = X[k-1],
    ``u`` (2,) = u[k-1] [m/s³].  :meth:`step` takes e[k] (2,) and the window of reference
    increments Δr[k+1 .. k+N] (N, 2).
    """

    __slots__ = ("gains", "X", "X_prev", "u", "_Ks", "_Kx", "_G", "_A", "_B", "_Bcol")

    def __init__(self, gains: PreviewGains) -> None:
        self.X = np.zeros((3, 2))
        self.X_prev = np.zeros((3, 2))
        self.u = np.zeros(2)
        self.set_gains(gains)

    def set_gains(self, gains: PreviewGains) -> None:
        """Swap gains, keeping the physical state (X, u).  If Δt changed, X[k-1] is re-derived
        for the new period under the current jerk: X_prev = A⁻¹ (X - B u)."""
        old = getattr(self, "gains", None)
        self.gains = gains
        self._Ks = gains.K_s
        self._Kx = gains.K_x
        self._G = gains.G
        self._A = gains.A
        self._B = gains.B
        self._Bcol = np.asarray(gains.B, dtype=float).reshape(-1, 1)  # B as a column: B u = np.outer(B, u)
        if old is not None and old.dt != gains.dt:
            self.X_prev = np.linalg.solve(self._A, self.X - np.outer(self._B, self.u))

    def reset(self, X0: np.ndarray | None = None) -> None:
        """At rest (ΔX = 0, u = 0) at ``X0`` (3, 2) (default 0)."""
        self.X = np.zeros((3, 2)) if X0 is None else np.array(X0, dtype=float).reshape(3, 2)
        self.X_prev = self.X.copy()
        self.u = np.zeros(2)

    def step(self, e: np.ndarray, dwindow: np.ndarray, integrate: bool | np.ndarray = True) -> np.ndarray:
        """One tick: u[k] (2,) [m/s³]; X advances to X[k+1].

        ``integrate=False`` drops the -K_s e[k] increment (anti-windup while saturated); a (2,)
        bool array does so per axis (only the saturated axis holds its integral).
        """
        X = self.X
        du = self._G @ dwindow - self._Kx @ (X - self.X_prev)
        if integrate is True:
            du -= self._Ks * e
        elif integrate is not False:
            du -= self._Ks * np.where(np.asarray(integrate, dtype=bool), e, 0.0)
        u = self.u + du
        self.u = u
        self.X_prev = X
        # np.outer(B, u) is this product (B as a column times u as a row), without its call overhead
        self.X = self._A @ X + self._Bcol * u
        return u
