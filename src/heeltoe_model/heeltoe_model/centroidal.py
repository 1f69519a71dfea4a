"""Centroidal momentum of the URDF tree for many samples at once, and the ZMP from its rate.

:func:`centroidal_batched` is Pinocchio's ``computeCentroidalMomentum`` (total COM ``c`` and the
angular momentum ``L`` about it) for N samples of a motion in one forward pass over the joints
of the tree :func:`build_centroidal_tree` reads from the model; :func:`zmp_from_momentum_rate`
turns ``c``, ``c̈`` and ``L̇`` into the multi-body ZMP (eq. 2.1-2.2 with the bodies' rotational
inertia).  :meth:`heeltoe_model.kinematics.RobotKinematics.whole_body_zmp` samples the motion
and derives the rates.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from heeltoe_model.joints import JOINT_NAMES
from heeltoe_model.leg_geometry import KinematicsError
from heeltoe_model.robot import GRAVITY
from heeltoe_model.rotations import rotation_matrices_from_quat

_BUFFERS = threading.local()  # per-thread scratch of centroidal_batched


@dataclass(frozen=True)
class TreeBody:
    """One joint of the URDF tree and the body it moves (:func:`build_centroidal_tree`):
    joint / parent ids, its axis (0, 1, 2: x, y, z; -1 for the free flyer), its column in
    JOINT_NAMES, the placement in the parent (R0 None: identity; p0 None: zero) and the body's
    mass, COM lever (None: zero) and inertia about the COM (inertia_diag (3, 1) when diagonal)."""

    joint: int
    parent: int
    axis: int
    col: int
    R0: np.ndarray | None
    p0: np.ndarray | None
    mass: float
    lever: np.ndarray | None
    inertia_diag: np.ndarray | None
    inertia: np.ndarray
    axisymmetric: bool = False  # diagonal with I_xx == I_yy (a cylinder or a square box about z)


_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


def build_centroidal_tree(model: pin.Model) -> list[TreeBody] | None:
    """The bodies of ``model`` (a free-flyer Pinocchio model) in tree order for
    :func:`centroidal_batched`, or None if a joint is not a revolute joint about a frame axis named
    in JOINT_NAMES (nor the free flyer at the root)."""
    tree: list[TreeBody] = []
    for i in range(1, model.njoints):
        M, Y = model.jointPlacements[i], model.inertias[i]
        R0, p0, inertia = np.array(M.rotation), np.array(M.translation), np.array(Y.inertia)
        diagonal = np.array_equal(inertia, np.diag(np.diag(inertia)))
        if i == 1:
            if model.joints[1].shortname() != "JointModelFreeFlyer" or not np.array_equal(R0, np.eye(3)) or np.any(p0):
                return None
            axis, col = -1, -1
        else:
            axis = _AXES.get(model.joints[i].shortname(), -1)
            if axis < 0 or model.names[i] not in JOINT_NAMES or model.parents[i] < 1:
                return None
            col = JOINT_NAMES.index(model.names[i])
        tree.append(
            TreeBody(
                joint=i, parent=int(model.parents[i]), axis=axis, col=col,
                R0=None if np.array_equal(R0, np.eye(3)) else R0, p0=p0 if np.any(p0) else None,
                mass=float(Y.mass), lever=np.array(Y.lever) if np.any(Y.lever) else None,
                inertia_diag=np.diag(inertia).copy()[:, None] if diagonal else None, inertia=inertia,
                axisymmetric=diagonal and inertia[0, 0] == inertia[1, 1],
            )
        )
    return tree


def centroidal_batched(
    tree: list[TreeBody], total_mass: float, pos: np.ndarray, quat: np.ndarray, qj: np.ndarray, vel: np.ndarray,
    omega: np.ndarray, dqj: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """COM (N, 3) and the angular momentum about it in odom axes (N, 3) of every sample:
    the base pose (pos, quat (x, y, z, w)), its velocity ``vel`` and angular velocity
    ``omega`` in odom, joint angles qj / rates dqj (N, 12) -- Pinocchio's
    ``computeCentroidalMomentum`` for all samples at once; ``total_mass`` M [kg].

    A forward pass over the tree: ``R_i = R_parent R0_i Rot_axis(q_i)``, ``o_i = o_parent +
    R_parent p0_i``, ``ω_i = ω_parent + R_parent R0_i e_axis q̇_i``, ``v_i = v_parent + ω_parent ×
    (o_i - o_parent)``; each body's COM ``c_i = o_i + R_i l_i`` moves with ``v_i + ω_i × R_i l_i``;
    ``c = Σ m_i c_i / M`` and ``L = Σ m_i (c_i - c) × ċ_i + R_i I_i R_iᵀ ω_i``, summed about the
    base origin and then moved to the COM."""

    n = pos.shape[0]
    Rb = np.ascontiguousarray(rotation_matrices_from_quat(quat).transpose(1, 2, 0))
    qT = np.ascontiguousarray(qj.T)
    rel, ang = centroidal_soa(
        tree, total_mass, Rb, np.ascontiguousarray(vel.T), np.ascontiguousarray(omega.T), np.cos(qT), np.sin(qT),
        np.ascontiguousarray(dqj.T),
    )
    assert rel.shape == (3, n)
    return pos + rel.T, ang.T


def centroidal_soa(
    tree: list[TreeBody], total_mass: float, Rb: np.ndarray, vel: np.ndarray, omega: np.ndarray, cos: np.ndarray,
    sin: np.ndarray, dqT: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`centroidal_batched` on structure-of-arrays inputs, so every operation runs on
    contiguous rows of N samples: the base rotations ``Rb`` (3, 3, N), its velocity ``vel`` and
    angular velocity ``omega`` (3, N) in odom, the cosines / sines of the joint angles and the
    joint rates ``dqT`` (12, N).  Returns the COM relative to the base origin and the angular
    momentum about the COM (3, N) each."""
    n = Rb.shape[-1]
    buf = _rotation_buffer(len(tree), n)
    frames: dict[int, _Frame] = {}
    mc = np.zeros((3, n))  # Σ m_i (c_i - o_base)
    lin = np.zeros((3, n))  # Σ m_i ċ_i
    kb = np.zeros((3, n))  # Σ m_i (c_i - o_base) × ċ_i + R_i I_i R_iᵀ ω_i
    children = _child_counts(tree)
    scratch = np.empty((3, n))
    for k_body, b in enumerate(tree):
        if b.joint == 1:  # o: relative to the base origin
            R, o, w, v = Rb, np.zeros((3, n)), omega, vel
        else:
            R, o, w, v = _child_frame(b, frames[b.parent], buf[k_body], cos, sin, dqT)
            children[b.parent] -= 1
            if children[b.parent] == 0:  # keep only the frames a later body still needs
                del frames[b.parent]
        frames[b.joint] = (R, o, w, v)
        if b.mass == 0.0:
            continue
        ci, mvi, spin = _body_momentum(b, R, o, w, v)
        mc += b.mass * ci
        lin += mvi
        kb += _cross(ci, mvi, scratch) + spin
    rel = mc / total_mass
    return rel, kb - _cross(rel, lin, scratch)


def _child_counts(tree: list[TreeBody]) -> dict[int, int]:
    """joint -> number of its children in ``tree``."""
    children = {b.joint: 0 for b in tree}
    for b in tree:
        if b.parent in children:
            children[b.parent] += 1
    return children


# ---- the batched centroidal momentum's per-body steps (structure of arrays: (3, N), (3, 3, N)) ----
def _cross(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """a × b of (3, N) vectors, row by row, written into ``out`` (3, N) if given (the same
    operations as ``np.stack([a1 b2 - a2 b1, ...])``)."""
    if out is None:
        out = np.empty(a.shape)
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        np.multiply(a[j], b[k], out=out[i])
        out[i] -= a[k] * b[j]
    return out


def _rotate(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """R x for rotations R (3, 3, N) and a constant x (3,) (its zero entries skipped)."""
    out = None
    for k in np.flatnonzero(x):
        term = R[:, k] * x[k]
        out = term if out is None else out + term
    return out if out is not None else np.zeros(R.shape[::2])


def _rotation_buffer(n_bodies: int, n: int) -> np.ndarray:
    """The rotations of all bodies (n_bodies, 3, 3, N) in one buffer kept per thread: fresh
    (3, 3, N) arrays that stay alive are each a new mmap and ~50 page faults (4x the arithmetic
    at N = 2701)."""
    local = _BUFFERS.__dict__
    buf = local.get("rotations")
    if buf is None or buf.shape != (n_bodies, 3, 3, n):
        buf = local["rotations"] = np.empty((n_bodies, 3, 3, n))
    return buf


_Frame = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # (R_i, o_i, ω_i, v_i) of a body


def _child_frame(b: TreeBody, parent: _Frame, R: np.ndarray, cos: np.ndarray, sin: np.ndarray, dqT: np.ndarray) -> _Frame:
    """Body ``b``'s (R_i, o_i, ω_i, v_i) from its parent's: ``R_i = R_p R0_i Rot_axis(q_i)`` written
    into ``R`` (3, 3, N), ``o_i = o_p + R_p p0_i``, ``v_i = v_p + ω_p × (o_i - o_p)``, ``ω_i = ω_p +
    R_p R0_i e_axis q̇_i``; ``cos``, ``sin``, ``dqT`` (12, N) of the joint angles / rates."""
    Rp, op, wp, vp = parent
    A = Rp if b.R0 is None else np.einsum("ijn,jk->ikn", Rp, b.R0)
    if b.p0 is not None:
        d = _rotate(Rp, b.p0)
        o, v = op + d, vp + _cross(wp, d)
    else:
        o, v = op, vp
    ax, c, s = b.axis, cos[b.col], sin[b.col]
    ia, ib = (ax + 1) % 3, (ax + 2) % 3  # e_a -> c e_a + s e_b, e_b -> -s e_a + c e_b
    R[:, ax] = A[:, ax]
    R[:, ia] = c * A[:, ia] + s * A[:, ib]
    R[:, ib] = c * A[:, ib] - s * A[:, ia]
    w = wp + A[:, ax] * dqT[b.col]
    return R, o, w, v


def _body_momentum(b: TreeBody, R: np.ndarray, o: np.ndarray, w: np.ndarray, v: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body ``b``'s COM ``c_i = o_i + R_i l_i``, linear momentum ``m_i (v_i + ω_i × R_i l_i)`` and
    spin ``R_i I_i R_iᵀ ω_i`` (3, N) from its frame (R_i, o_i, ω_i, v_i)."""
    if b.lever is not None:
        r = _rotate(R, b.lever)
        ci, vi = o + r, v + _cross(w, r)
    else:
        ci, vi = o, v
    mvi = b.mass * vi
    if b.axisymmetric:  # I = I_xx 1 + (I_zz - I_xx) e_z e_zᵀ: R I Rᵀ ω = I_xx ω + (I_zz - I_xx) (z·ω) z
        z = R[:, 2]
        spin = b.inertia[0, 0] * w + ((b.inertia[2, 2] - b.inertia[0, 0]) * (z[0] * w[0] + z[1] * w[1] + z[2] * w[2])) * z
    else:
        wl = np.einsum("jkn,jn->kn", R, w)  # R_iᵀ ω
        Iwl = b.inertia_diag * wl if b.inertia_diag is not None else b.inertia @ wl
        spin = np.einsum("ijn,jn->in", R, Iwl)
    return ci, mvi, spin


def zmp_from_momentum_rate(
    mass: float, com: np.ndarray, com_acc: np.ndarray, ang_momentum_rate: np.ndarray
) -> np.ndarray:
    """ZMP (N, 2) [m] on z = 0 from COM (N,3) [m], c̈ (N,3) [m/s²] and L̇ about the COM (N,3) [N m].

    See :meth:`RobotKinematics.whole_body_zmp` for the derivation.
    """
    c, a, dL = np.atleast_2d(com), np.atleast_2d(com_acc), np.atleast_2d(ang_momentum_rate)
    fz = mass * (a[:, 2] + GRAVITY)
    if np.any(fz <= 0.0):
        k = int(np.flatnonzero(fz <= 0.0)[0])
        raise KinematicsError(
            f"vertical COM acceleration {a[k, 2]:.3f} m/s² <= -g at sample {k}: the robot would leave the ground"
        )
    x = (fz * c[:, 0] - mass * c[:, 2] * a[:, 0] - dL[:, 1]) / fz
    y = (fz * c[:, 1] - mass * c[:, 2] * a[:, 1] + dL[:, 0]) / fz
    return np.stack([x, y], axis=1)
