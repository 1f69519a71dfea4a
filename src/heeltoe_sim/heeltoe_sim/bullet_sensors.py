"""The ankle force-torque sensors of the PyBullet world (:mod:`heeltoe_sim.backend`, "Force-torque
sensors"): the wrench the ground exerts on a foot, from Bullet's contact points.

A contact tuple of ``p.getContactPoints`` gives the point on the ground ``c_i`` (index 6), the
normal ``n_i`` from the ground to the foot (7), the normal force ``N_i`` (9) and the friction
forces ``φ1_i, φ2_i`` (10, 12) along ``d1_i, d2_i`` (11, 13), the friction terms as the force on
the ground:

    f_i = N_i n_i - φ1_i d1_i - φ2_i d2_i          (ground on foot, world axes)
    F = R_aᵀ Σ f_i ,    τ = R_aᵀ Σ (c_i - a) × f_i

about the ankle point ``a``, in the ankle frame ``R_a``.  No rclpy here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pybullet as p

from heeltoe_msgs_py.contract import SIDES
from heeltoe_sim.backend_base import pitch_of


def rot(q_xyzw: Sequence[float] | np.ndarray) -> np.ndarray:
    """The rotation matrix (3, 3) of a quaternion (x, y, z, w), by PyBullet."""
    return np.asarray(p.getMatrixFromQuaternion(q_xyzw), dtype=float).reshape(3, 3)


def contact_wrench(contacts: Sequence[Any], a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(contact points (K, 3) on the ground, Σ f_i (3,), Σ (c_i - a) × f_i (3,)) in world axes
    of one foot's ``contacts`` about the ankle point ``a``."""
    if not contacts:
        return np.zeros((0, 3)), np.zeros(3), np.zeros(3)
    pts = np.array([c[6] for c in contacts], dtype=float)  # on the ground [m]
    normal = np.array([c[7] for c in contacts], dtype=float)
    scal = np.array([(c[9], c[10], c[12]) for c in contacts], dtype=float)
    d1 = np.array([c[11] for c in contacts], dtype=float)
    d2 = np.array([c[13] for c in contacts], dtype=float)
    f = scal[:, 0:1] * normal - scal[:, 1:2] * d1 - scal[:, 2:3] * d2  # ground on foot
    return pts, f.sum(axis=0), np.cross(pts - a, f).sum(axis=0)


def add_feet_wrenches(
    acc: list[float], states: Sequence[Any], contacts: Sequence[Any], ankle_links: dict[str, int], full: bool
) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """Add both feet's sensor wrenches (l: force, torque, r: force, torque) to ``acc`` [12],
    exactly as :func:`contact_wrench` and ``R_aᵀ`` compute them (the same floating-point
    operations in the same order, tested bit for bit) in plain floats instead of small numpy
    arrays.  ``states``: ``getLinkStates`` of the ankle links (``full``: ankle, sole per foot),
    ``contacts``: every contact of the robot with the ground.  With ``full``, also returns per
    foot (contact points (K, 3), sole pose (x, y, z, pitch))."""
    stride = 2 if full else 1
    extra: list[tuple[np.ndarray, np.ndarray]] | None = [] if full else None
    for j, side in enumerate(SIDES):
        ankle = states[stride * j]
        link = ankle_links[side]
        ax, ay, az = ankle[4]
        mine = [c for c in contacts if c[3] == link and c[4] == -1]
        sx = sy = sz = tx = ty = tz = 0.0
        for n_c, c in enumerate(mine):
            px, py, pz = c[6]
            nx, ny, nz = c[7]
            fn, f1, f2 = c[9], c[10], c[12]
            d1x, d1y, d1z = c[11]
            d2x, d2y, d2z = c[13]
            fx = fn * nx - f1 * d1x - f2 * d2x  # ground on foot (see contact_wrench)
            fy = fn * ny - f1 * d1y - f2 * d2y
            fz = fn * nz - f1 * d1z - f2 * d2z
            rx, ry, rz = px - ax, py - ay, pz - az
            mx, my, mz = ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx  # np.cross's order
            if n_c == 0:  # numpy's sum over axis 0 starts from the first row
                sx, sy, sz, tx, ty, tz = fx, fy, fz, mx, my, mz
            else:
                sx += fx
                sy += fy
                sz += fz
                tx += mx
                ty += my
                tz += mz
        m = p.getMatrixFromQuaternion(ankle[5])  # R row-major; R.T @ v, numpy's order
        o = 6 * j
        acc[o] += m[0] * sx + m[3] * sy + m[6] * sz
        acc[o + 1] += m[1] * sx + m[4] * sy + m[7] * sz
        acc[o + 2] += m[2] * sx + m[5] * sy + m[8] * sz
        acc[o + 3] += m[0] * tx + m[3] * ty + m[6] * tz
        acc[o + 4] += m[1] * tx + m[4] * ty + m[7] * tz
        acc[o + 5] += m[2] * tx + m[5] * ty + m[8] * tz
        if extra is not None:
            pts = np.array([c[6] for c in mine], dtype=float) if mine else np.zeros((0, 3))
            sole = states[stride * j + 1]
            extra.append((pts, sole_pose_of(sole)))
    return extra


def sole_pose_of(sole_state: Sequence[Any]) -> np.ndarray:
    """(x, y, z, pitch) of a sole link from its ``getLinkState`` (world frame, index 4 / 5)."""
    return np.array([sole_state[4][0], sole_state[4][1], sole_state[4][2], pitch_of(rot(sole_state[5]))])
