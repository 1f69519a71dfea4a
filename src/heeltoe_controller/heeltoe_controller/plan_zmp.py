"""The plan's own ZMP on the control grid, p_plan, which the preview error compares the reference with.

ε = p_ref - p_plan is the planner's model mismatch the controller corrects (thesis ch. 5,
:mod:`heeltoe_controller.controller`); :class:`PlanZmp` gives p_plan for the plan ZMP model
(``plan_zmp_model``) and keeps the whole-body one of the last grid (its computation takes a
few milliseconds per plan).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from heeltoe_controller.reference import ReferenceGrid, ReferenceTrajectory


class PlanZmp:
    """p_plan of a grid (see :meth:`__call__`); the whole-body ZMP of the last grid is kept."""

    def __init__(self) -> None:
        self._cache: dict[tuple[int, str], tuple[ReferenceGrid, np.ndarray]] = {}

    def __call__(self, ref: ReferenceTrajectory, grid: ReferenceGrid, model: str) -> np.ndarray:
        """p_plan (K, 2): the ZMP the planned motion itself produces, on the grid [m].

        ``three_mass``: eq. (2.3)-(2.4) of the plan's three masses (the thesis' controller);
        ``whole_body``: the multi-body ZMP of the planned joint motion on the URDF
        (:meth:`heeltoe_model.kinematics.RobotKinematics.whole_body_zmp`).  The planner's
        whole-body correction already made the latter equal the reference (3.9 mm RMS at
        table 7.1) while the three-mass ZMP of that corrected trunk differs from it by the
        correction itself (~8 cm): with ``three_mass`` the controller would "correct" the plan
        back by that much.  ε = p_ref - p_plan is then only what is left of the modelling error.
        """
        if model == "three_mass":
            return grid.zmp_model
        key = (id(grid), model)
        cached = self._cache.get(key)
        if cached is not None and cached[0] is grid:
            return cached[1]
        kin: Any = ref.kinematics
        zmp = np.asarray(kin.whole_body_zmp(grid.t, grid.trunk_pos, grid.trunk_quat, grid.q), dtype=float)
        n = grid.n_plan
        if n < zmp.shape[0]:
            zmp[n:] = zmp[n - 1]  # held after the end (the motion is at rest there)
        self._cache = {key: (grid, zmp)}
        return zmp
