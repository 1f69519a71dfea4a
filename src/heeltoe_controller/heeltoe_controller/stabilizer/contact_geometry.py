"""Where the planned feet touch the ground: the per-plan tables the walk aids look up.

:class:`ContactGeometry` is computed once per plan and parameter set, off the control tick
(:meth:`heeltoe_controller.controller.PreviewController.prepare`), from the reference on the
control grid (K ticks, feet l = 0, r = 1, sole frames in ``odom``):

- lowest edge h_i[k] [m]: the height of the planned sole's lower edge, heel or toe,
  ``min(z_sole + s_heel R_zx, z_sole + s_toe R_zx)`` (s_heel = ``heel_offset``,
  s_toe = ``toe_offset`` along the sole's x axis, R_zx the z of that axis);
- in swing: h_i[k] > ``SWING_TOLERANCE`` (0.3 mm) -- stricter than the grid's ``contact``
  (an edge within 2 mm, used for the support polygon);
- contact segments: the segment on which foot i can put its centre of pressure along its x axis,
  heel edge .. toe edge when flat (|R_zx| <= 0.01), the edge it rests on (twice) when pitched;
- the load share α_r[k] of the right foot for the reference ZMP (:func:`load_share_right`);
- the CoP targets s_d, t_d of each foot (:func:`cop_targets`).

Nothing here changes during a walk; the aids' state lives in their own classes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heeltoe_controller.reference import ReferenceGrid
from heeltoe_model.robot import RobotParams

SWING_TOLERANCE = 3e-4  # [m] a planned sole whose lowest edge is higher than this is in the air
FLAT_PITCH = 0.01  # [-] |z of the sole's x axis| up to which a foot counts as flat (~0.57 deg)
COP_SIDE_MARGIN = 0.01  # [m] a flat foot's lateral CoP target stays this far inside the sole


def lowest_edge(robot: RobotParams, g: ReferenceGrid) -> np.ndarray:
    """(K, 2): height [m] of each planned sole's lowest edge, heel or toe, per grid tick (l, r)."""
    z_heel = g.sole_p[..., 2] + robot.heel_offset * g.sole_R[..., 2, 0]
    z_toe = g.sole_p[..., 2] + robot.toe_offset * g.sole_R[..., 2, 0]
    return np.minimum(z_heel, z_toe)


def contact_segments(robot: RobotParams, g: ReferenceGrid) -> tuple[np.ndarray, np.ndarray]:
    """(segments (K, 2, 2, 2), both_flat (K,)): per grid tick and foot (l, r) the xy [m] of the
    two ends (heel, toe) of the segment on which the planned foot can put its centre of pressure
    along its x axis -- the heel and toe edges' mid points when it is flat, the edge it rests on
    twice when it is pitched -- and whether both planned feet are flat and in contact."""
    out = np.empty((g.size, 2, 2, 2))
    flat = np.ones(g.size, dtype=bool)
    for i in range(2):
        R = g.sole_R[:, i]  # (K, 3, 3)
        p = g.sole_p[:, i]
        heel = (p + R[:, :, 0] * robot.heel_offset)[:, :2]
        toe = (p + R[:, :, 0] * robot.toe_offset)[:, :2]
        pitch_z = R[:, 2, 0]  # z of the foot's x axis: < 0 toe down (heel up), > 0 toe up
        toe_down, heel_down = (pitch_z < -FLAT_PITCH)[:, None], (pitch_z > FLAT_PITCH)[:, None]
        out[:, i, 0] = np.where(toe_down, toe, heel)
        out[:, i, 1] = np.where(heel_down, heel, toe)
        flat &= np.abs(pitch_z) <= FLAT_PITCH
    flat &= g.contact[:, 0] & g.contact[:, 1]
    return out, flat


def load_share_right(segments: np.ndarray, zmp: np.ndarray) -> np.ndarray:
    """(K,): α_r, the share of the vertical load the right foot should carry in double support
    for the reference ZMP p_ref = ``zmp`` (K, 2), from where each planned foot can put its own
    centre of pressure (``segments`` of :func:`contact_segments`).  Along the line between the
    segments' mid points m_l -> m_r, s(p) = (p - m_l)·(m_r - m_l) / |m_r - m_l|², with s_l the
    left segment's end nearest the right foot and s_r the right segment's end nearest the left:

        α_r = 0 if s(p_ref) <= s_l,   1 if s(p_ref) >= s_r,   (s(p_ref) - s_l) / (s_r - s_l) between

    so a reference on a flat foot asks nothing of the other foot (the heel that has just touched
    down ahead of a flat stance foot, the toe about to lift behind a flat new stance foot), and
    the split is forced only where the reference lies between the two supports.  Overlapping
    segments (feet side by side): the mid points, s_l = 0, s_r = 1; coincident mid points: 0.5."""
    mid = segments.mean(axis=2)  # (K, foot, xy)
    d = mid[:, 1] - mid[:, 0]
    n2 = np.einsum("kj,kj->k", d, d)
    ok = n2 >= 1e-12
    n2 = np.where(ok, n2, 1.0)
    s_ends = np.einsum("kfej,kj->kfe", segments - mid[:, 0, None, None, :], d) / n2[:, None, None]
    s_ref = np.einsum("kj,kj->k", zmp - mid[:, 0], d) / n2
    s_l, s_r = s_ends[:, 0].max(axis=1), s_ends[:, 1].min(axis=1)
    overlap = s_r - s_l < 1e-9
    s_l, s_r = np.where(overlap, 0.0, s_l), np.where(overlap, 1.0, s_r)
    share: np.ndarray = np.where(ok, np.clip((s_ref - s_l) / (s_r - s_l), 0.0, 1.0), 0.5)
    return share


def cop_targets(
    robot: RobotParams, g: ReferenceGrid, segments: np.ndarray, zmp_ctrl: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(s_d, t_d), each (K, 2) [m]: where each foot should have its centre of pressure, along its
    x axis (s_d) and y axis (t_d) from the sole origin.  s_d is the ZMP the preview law aims at,
    p_ctrl = p_ref + edge margin (``zmp_ctrl``), projected on the foot's x axis x_f and clamped
    into its contact segment [a, b] (:func:`contact_segments`),

        s_d = min(max(a, b), max(min(a, b), (p_ctrl - o)·x_f));

    t_d is 0 (the foot's centre line) for a foot on its heel or toe edge, else
    (p_ctrl - o)·y_f clamped ``COP_SIDE_MARGIN`` inside the sole (o: the sole origin)."""
    s_d = np.empty((g.size, 2))
    t_d = np.empty((g.size, 2))
    hw = 0.5 * robot.foot_width - COP_SIDE_MARGIN
    for i in range(2):
        R = g.sole_R[:, i]
        o = g.sole_p[:, i, :2]
        xf = R[:, :2, 0] / np.maximum(1e-9, np.linalg.norm(R[:, :2, 0], axis=1))[:, None]
        yf = R[:, :2, 1] / np.maximum(1e-9, np.linalg.norm(R[:, :2, 1], axis=1))[:, None]
        a = np.einsum("kj,kj->k", segments[:, i, 0] - o, xf)
        b = np.einsum("kj,kj->k", segments[:, i, 1] - o, xf)
        sa = np.einsum("kj,kj->k", zmp_ctrl - o, xf)
        s_d[:, i] = np.minimum(np.maximum(a, b), np.maximum(np.minimum(a, b), sa))
        ta = np.clip(np.einsum("kj,kj->k", zmp_ctrl - o, yf), -hw, hw)
        t_d[:, i] = np.where(np.abs(R[:, 2, 0]) > FLAT_PITCH, 0.0, ta)
    return s_d, t_d


@dataclass(frozen=True)
class ContactGeometry:
    """The contact tables of one plan on its control grid (module docstring); K = ``grid.size``."""

    grid: ReferenceGrid
    lowest_edge: np.ndarray  # (K, 2) h_i [m]
    in_swing: np.ndarray  # (K, 2) bool: h_i > SWING_TOLERANCE
    segments: np.ndarray  # (K, 2, 2, 2) CoP segment ends (heel, toe) xy per foot [m]
    both_flat: np.ndarray  # (K,) bool: both feet flat and in contact
    share_right: np.ndarray  # (K,) α_r [-] for the reference ZMP p_ref
    cop_s: np.ndarray  # (K, 2) s_d [m] along each foot's x axis from its sole origin
    cop_t: np.ndarray  # (K, 2) t_d [m] along each foot's y axis

    @classmethod
    def from_grid(cls, robot: RobotParams, grid: ReferenceGrid, zmp_ctrl: np.ndarray) -> ContactGeometry:
        """The tables for ``grid`` with the preview law's aim ``zmp_ctrl`` (K, 2) [m]."""
        low = lowest_edge(robot, grid)
        seg, flat = contact_segments(robot, grid)
        s_d, t_d = cop_targets(robot, grid, seg, zmp_ctrl)
        return cls(grid, low, low > SWING_TOLERANCE, seg, flat, load_share_right(seg, grid.zmp), s_d, t_d)
