"""The trunk pose the controller tick uses without the estimator (step 2 of the tick).

``trunk_state_source``:

* ``'odom'``: the ground-truth base pose of the observation;
* ``'kinematics'``: leg kinematics + IMU, the orientation from the IMU and the position such that
  the planned support foot sits at its planned pose: ``p_base = p_sole,plan - R_imu leg_fk(q)_p``
  (before any plan: the left sole at y = hip_width / 2 under the origin).

The third source, ``'estimator'`` (:mod:`heeltoe_controller.estimator`), is stateful and runs in
the controller itself.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from heeltoe_controller.reference import ReferenceGrid
from heeltoe_model.rotations import rotation_matrix_from_quat
from heeltoe_msgs_py.contract import SIDES
from heeltoe_msgs_py.types import Observation


def trunk_pose(
    obs: Observation,
    source: str,
    fk: Callable[[str, np.ndarray], tuple[np.ndarray, np.ndarray]],
    grid: ReferenceGrid | None,
    k: int,
    hip_width: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of base_link in odom at plan tick ``k`` (clipped to the grid) from ``source``
    (``'odom'`` or ``'kinematics'``, see the module docstring); ``fk(side, q6)`` the leg FK."""
    if source == "odom":
        return rotation_matrix_from_quat(obs.base_orientation), np.asarray(obs.base_position, dtype=float)
    R_imu = rotation_matrix_from_quat(obs.imu_orientation)
    if grid is None:
        sup, p_sole = 0, np.array([0.0, 0.5 * hip_width, 0.0])
    else:
        kk = min(k, grid.size - 1)
        sup = int(grid.support[kk])
        p_sole = grid.sole_p[kk, sup]
    side = SIDES[sup]
    _, p_fk = fk(side, obs.q[6 * sup : 6 * sup + 6])
    return R_imu, p_sole - R_imu @ p_fk
