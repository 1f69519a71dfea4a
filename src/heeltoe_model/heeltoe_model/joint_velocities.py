"""Joint velocities from sole velocities (thesis 6.5, eq. 6.12-6.13).

Eq. (6.12): the sole's twist relative to base_link is linear in the joint rates,
``ẋ = J(q) q̇``.  The thesis writes the sagittal 3x3 case; the legs have six joints and the sole
six task-space DoF, so here ``J`` is the 6x6 geometric Jacobian of ``<side>sole`` relative to
base_link, rows ``[v; ω]`` (linear velocity of the sole origin, angular velocity, both in
base_link axes -- Pinocchio's ``LOCAL_WORLD_ALIGNED`` on the fixed-base model), and eq. (6.13)

    q̇ = J(q)⁻¹ ẋ

holds wherever the leg is not singular.  The leg is singular when the knee is straight
(``q4 = 0``: the hip-ankle distance cannot grow); there the inverse is replaced by the damped
inverse ``Σ σ_i / (σ_i² + λ²) v_i u_iᵀ`` with ``λ² = (1 - (σ_min/ε)²) λ_max²`` for
``σ_min < ε`` and ``λ = 0`` otherwise (Nakamura & Hanafusa's variable damping), so the result
is exactly eq. (6.13) away from the singularity and bounded at it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.leg_geometry import KinematicsError

SINGULAR_THRESHOLD = 1e-3  # ε: smallest singular value [m or -] below which damping starts
MAX_DAMPING = 1e-2  # λ_max


def damped_inverse_solve(
    J: np.ndarray, xdot: np.ndarray, eps: float = SINGULAR_THRESHOLD, lam_max: float = MAX_DAMPING
) -> np.ndarray:
    """``J⁻¹ ẋ`` for (N, 6, 6) Jacobians and (N, 6) twists, damped near singularities (see module)."""
    U, S, Vt = np.linalg.svd(J)
    smin = S[:, -1]
    lam2 = np.where(smin < eps, (1.0 - (smin / eps) ** 2) * lam_max * lam_max, 0.0)
    coef = np.einsum("nji,nj->ni", U, xdot) * (S / (S * S + lam2[:, None]))
    return np.einsum("nji,nj->ni", Vt, coef)


def _check(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise KinematicsError(f"{name} must be a finite array of shape {shape}; got {arr.shape}")
    return arr


def leg_joint_velocities(
    kin: RobotKinematics, side: str, q6: Any, v_sole_in_base: Any
) -> np.ndarray:
    """Eq. (6.13): joint rates q̇ (6,) [rad/s] of ``side``'s leg at joints ``q6`` (6,) [rad]
    that move ``<side>sole`` with twist ``v_sole_in_base = [v (3,) [m/s], ω (3,) [rad/s]]``
    relative to base_link (base_link axes), from Pinocchio's 6x6 frame Jacobian."""
    q6 = _check("q6", q6, (6,))
    xdot = _check("v_sole_in_base", v_sole_in_base, (6,))
    J = kin.leg_jacobian(side, q6)
    return damped_inverse_solve(J[None], xdot[None])[0]


def leg_joint_velocities_many(
    kin: RobotKinematics, side: str, q6: Any, v_sole_in_base: Any
) -> np.ndarray:
    """Vectorised eq. (6.13) for a trajectory: q (N, 6), twists (N, 6) -> q̇ (N, 6).

    Uses the closed-form Jacobian :meth:`RobotKinematics.leg_jacobian_many`, which equals
    Pinocchio's (tested to 1e-12) and is evaluated for all samples at once.
    """
    q = np.asarray(q6, dtype=float)
    xdot = np.asarray(v_sole_in_base, dtype=float)
    if q.ndim != 2 or q.shape[1] != 6 or xdot.shape != q.shape:
        raise KinematicsError(f"q6 and v_sole_in_base must both be (N, 6); got {q.shape} and {xdot.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(xdot))):
        raise KinematicsError("q6 or v_sole_in_base has non-finite values")
    return damped_inverse_solve(kin.leg_jacobian_many(side, q), xdot)


def sole_twist_from_poses(t: Any, R: Any, p: Any) -> np.ndarray:
    """Twists (N, 6) ``[ṗ, ω]`` of sampled sole poses R (N,3,3), p (N,3) relative to base_link.

    Second-order finite differences in time (``np.gradient``, non-uniform ``t`` allowed):
    ``ṗ`` directly, ``ω = vee(Ṙ Rᵀ)`` (the angular velocity in base_link axes).
    """
    t = np.asarray(t, dtype=float)
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    n = t.size
    if t.ndim != 1 or n < 3 or R.shape != (n, 3, 3) or p.shape != (n, 3):
        raise KinematicsError(f"need t (N,), R (N,3,3), p (N,3) with N >= 3; got {t.shape}, {R.shape}, {p.shape}")
    if not np.all(np.diff(t) > 0.0):
        raise KinematicsError("t must be strictly increasing")
    dp = np.gradient(p, t, axis=0, edge_order=2)
    dR = np.gradient(R, t, axis=0, edge_order=2)
    W = np.einsum("nij,nkj->nik", dR, R)  # Ṙ Rᵀ (skew)
    omega = 0.5 * np.stack([W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0], W[:, 1, 0] - W[:, 0, 1]], axis=1)
    return np.concatenate([dp, omega], axis=1)


__all__ = [
    "MAX_DAMPING",
    "SINGULAR_THRESHOLD",
    "damped_inverse_solve",
    "leg_joint_velocities",
    "leg_joint_velocities_many",
    "sole_twist_from_poses",
]
