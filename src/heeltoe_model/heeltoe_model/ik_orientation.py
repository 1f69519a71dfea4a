"""Orientation metrics of the sampling IK (thesis 6.4.3, eq. 6.7-6.11).

Modified Rodrigues parameters (eq. 6.10, inverse eq. 6.11), the quaternion log distance
(eq. 6.8), the inner-product distance (eq. 6.9) and its metric chordal form, and the weighted
SE(3) distance (eq. 6.7) that ranks the database's candidates.
"""

from __future__ import annotations

import numpy as np


def mrp_from_quat(q_xyzw: np.ndarray) -> np.ndarray:
    """Modified Rodrigues parameters, eq. (6.10): ``r = (x, y, z) / (w + 1)``; (..., 4) -> (..., 3).

    ``q`` and ``-q`` are the same rotation but have different MRPs; we take the one of the
    ``w >= 0`` hemisphere, where ``|r| = tan(θ/4) <= 1`` and the only singularity
    (``w = -1``, θ = 2π) is never met.
    """
    q = np.asarray(q_xyzw, dtype=float)
    q = np.where(q[..., 3:4] < 0.0, -q, q)
    return q[..., :3] / (q[..., 3:4] + 1.0)


def quat_from_mrp(r: np.ndarray) -> np.ndarray:
    """Inverse of eq. (6.10), eq. (6.11): unit quaternion (x, y, z, w) of MRPs ``r`` (..., 3)."""
    r = np.asarray(r, dtype=float)
    n2 = np.sum(r * r, axis=-1, keepdims=True)
    return np.concatenate([2.0 * r / (n2 + 1.0), -(n2 - 1.0) / (n2 + 1.0)], axis=-1)


def _quat_relative(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """``q1⁻¹ ⊗ q2`` for unit quaternions (..., 4) in (x, y, z, w) order."""
    x1, y1, z1, w1 = -q1[..., 0], -q1[..., 1], -q1[..., 2], q1[..., 3]  # conjugate
    x2, y2, z2, w2 = q2[..., 0], q2[..., 1], q2[..., 2], q2[..., 3]
    return np.stack(
        [
            w1 * x2 + w2 * x1 + y1 * z2 - z1 * y2,
            w1 * y2 + w2 * y1 + z1 * x2 - x1 * z2,
            w1 * z2 + w2 * z1 + x1 * y2 - y1 * x2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ],
        axis=-1,
    )


def quaternion_log_distance(q1: np.ndarray, q2: np.ndarray) -> np.ndarray | float:
    """Eq. (6.8): ``ρ_r = ‖log(Q1⁻¹ Q2)‖`` for unit quaternions (x, y, z, w), (..., 4).

    The quaternion logarithm of a rotation by θ about u is ``(0, θ/2 u)``, so ``ρ_r = θ/2``
    with θ ∈ [0, π] the geodesic angle between the rotations (``Q`` and ``-Q`` identified:
    we take the log of the representative with ``w >= 0``).  This is half the Riemannian
    distance on SO(3), hence a metric (triangle inequality included).  Computed as
    ``atan2(|vec|, |w|)`` of ``Q1⁻¹ Q2`` (accurate also near 0).
    """
    d = _quat_relative(np.asarray(q1, dtype=float), np.asarray(q2, dtype=float))
    out = np.arctan2(np.linalg.norm(d[..., :3], axis=-1), np.abs(d[..., 3]))
    return float(out) if np.ndim(out) == 0 else out


def quaternion_inner_distance(q1: np.ndarray, q2: np.ndarray, w_r: float = 1.0) -> np.ndarray | float:
    """Eq. (6.9) (Kuffner 2004): ``ρ_r = w_r (1 - |λ|)``, ``λ = Q1 · Q2`` (4-D dot product).

    Note on the thesis' claim: ``1 - |λ| = 1 - cos(θ/2)`` grows like θ²/8 for small angles,
    so as written it does *not* satisfy the triangle inequality (θ = 2a vs a + a gives
    ``1 - cos a > 2 (1 - cos(a/2))``; see the tests).  What does hold, and what the database
    needs, is: it is zero iff the rotations are equal, symmetric, invariant to ``Q -> -Q``,
    and a strictly increasing function of the geodesic angle -- so it ranks neighbours exactly
    as eq. (6.8) does.  Its square root ``sqrt(2 (1 - |λ|)) = min(‖Q1 - Q2‖, ‖Q1 + Q2‖)`` is
    the chordal distance on the quaternion sphere modulo sign, which is a true metric
    (:func:`quaternion_chordal_distance`).
    """
    lam = np.sum(np.asarray(q1, dtype=float) * np.asarray(q2, dtype=float), axis=-1)
    out = w_r * (1.0 - np.minimum(np.abs(lam), 1.0))
    return float(out) if np.ndim(out) == 0 else out


def quaternion_chordal_distance(q1: np.ndarray, q2: np.ndarray) -> np.ndarray | float:
    """``sqrt(2 (1 - |λ|)) = min(‖Q1 - Q2‖, ‖Q1 + Q2‖)``: the metric version of eq. (6.9).

    Computed from the second form, which does not cancel catastrophically for Q1 ≈ ±Q2 (see
    :func:`quaternion_inner_distance`).
    """
    a = np.asarray(q1, dtype=float)
    b = np.asarray(q2, dtype=float)
    out = np.minimum(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))
    return float(out) if np.ndim(out) == 0 else out


def se3_distance(
    p0: np.ndarray, q0: np.ndarray, p1: np.ndarray, q1: np.ndarray, w_t: float = 1.0, w_r: float = 1.0
) -> np.ndarray | float:
    """Eq. (6.7): ``ρ = w_t ‖X0 - X1‖ + w_r ρ_r(R0, R1)`` with ρ_r of eq. (6.8).

    ``p`` positions (..., 3) [m], ``q`` unit quaternions (..., 4) (x, y, z, w).  A sum of two
    metrics with positive weights, so again a metric on SE(3).
    """
    dp = np.linalg.norm(np.asarray(p0, dtype=float) - np.asarray(p1, dtype=float), axis=-1)
    out = w_t * dp + w_r * np.asarray(quaternion_log_distance(q0, q1))
    return float(out) if np.ndim(out) == 0 else out
