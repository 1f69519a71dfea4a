"""Single-support ZMP edge margin (beyond the thesis): a per-plan shift of the ZMP the preview law
aims at, ``p_ctrl = p_ref + m`` (config ``zmp_edge_margin``; 0: off, the thesis).

The thesis' single-support ZMP (eq. 3.14-3.16) runs from the stance foot's heel edge to its toe
edge with zero speed at both ends, so for ~150 ms after the double support and before the next
one the reference sits within a few millimetres of an edge.  The real robot's ZMP (whole-body
dynamics, tracking errors) cannot follow it past the edge: the foot tips about it (in PyBullet
the whole robot rocked back on the new stance heel after every double support, its ZMP on the
heel edge behind the reference).  The margin is a bias of at most ``margin`` at the ends of each
single support that the walk pays to keep the stance foot from tipping; ``zmp_reference`` (and
every error the controller reports) stays the plan's p_ref.  Margins tried: docs/experiments.md.
"""

from __future__ import annotations

import numpy as np

from heeltoe_controller.reference import ReferenceGrid
from heeltoe_controller.stabilizer.contact_geometry import SWING_TOLERANCE, lowest_edge
from heeltoe_model.robot import RobotParams

SINGLE_SUPPORT_FLAT = 1e-3  # [-] |z of the stance sole's x axis| up to which it counts as flat here


def edge_margin(robot: RobotParams, g: ReferenceGrid, margin: float) -> np.ndarray:
    """(K, 2): the shift m [m] of the ZMP the preview law aims at, p_ctrl = p_ref + m.

    With the stance foot i flat (|R_zx| <= ``SINGLE_SUPPORT_FLAT``) on the ground (lowest edge
    below ``SWING_TOLERANCE``) and the other foot in the air (single support), the reference's
    coordinate s = (p_ref - o_i)·x_f along the stance foot's x axis x_f (s_heel = ``heel_offset``,
    s_toe = ``toe_offset`` from the sole origin o_i) is pushed inside by

        m = ( max(0, s_heel + margin - s) - max(0, s - (s_toe - margin)) ) x_f,

    and m = 0 elsewhere (double support, start, end: there the reference must reach the edges)."""
    out = np.zeros((g.size, 2))
    low = lowest_edge(robot, g)
    lowest = [low[:, 0], low[:, 1]]
    for i in range(2):
        R, p = g.sole_R[:, i], g.sole_p[:, i]
        xf = R[:, :2, 0] / np.linalg.norm(R[:, :2, 0], axis=1)[:, None]
        single = (
            (np.abs(R[:, 2, 0]) <= SINGLE_SUPPORT_FLAT) & (lowest[i] < SWING_TOLERANCE) & (lowest[1 - i] > SWING_TOLERANCE)
        )
        s = np.einsum("kj,kj->k", g.zmp - p[:, :2], xf)
        ms = np.maximum(0.0, robot.heel_offset + margin - s) - np.maximum(0.0, s - (robot.toe_offset - margin))
        out += np.where(single[:, None], ms[:, None] * xf, 0.0)
    return out
