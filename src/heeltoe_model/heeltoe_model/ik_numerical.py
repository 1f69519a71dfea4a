"""Numerical leg IK (thesis 6.4.1): :class:`NumericalLegIK`.

Damped least squares (Gauss-Newton with Levenberg damping) on Pinocchio's SE(3) error of the
sole placement, with seeded random restarts (the role TRAC-IK has in the thesis).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from heeltoe_model.ik_common import IKError, LegIK, _as_target, _as_targets, _fmt_target
from heeltoe_model.joints import LEG_JOINTS, SIDES
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import RobotParams, stand_pose


class NumericalLegIK(LegIK):
    """Damped least-squares IK on Pinocchio's SE(3) error with random restarts (6.4.1).

    The fixed-base Pinocchio model (base_link = world, the other leg at zero) gives the sole
    placement ``M(q)`` and its Jacobian columns for the six joints of this leg.  Each
    iteration (Gauss-Newton with Levenberg damping λ)::

        e  = log6(M(q)⁻¹ M_d)                    (twist error in the sole frame, eq. of [49] ch. 4)
        J  = -Jlog6(M_d⁻¹ M(q)) J_sole,local(q)  (Jacobian of e)
        Δq = -Jᵀ (J Jᵀ + λ I)⁻¹ e,   q <- clip(q + Δq, q_min, q_max)

    until ``|e| < tolerance``.  If an attempt stalls (``max_iterations``) the solver restarts
    from a seeded random configuration inside the joint limits, like the thesis' repeated
    TRAC-IK calls ("all feasible configurations solved in under three iterations").  Targets
    farther than l_t + l_s from the hip fail at once; the joint limits always hold (projection).
    ``last_attempts`` holds the number of attempts the last :meth:`solve` used.
    """

    method = "numerical"
    position_tolerance = 1e-6
    orientation_tolerance = 1e-6

    def __init__(
        self,
        robot: RobotParams,
        kinematics: RobotKinematics | None = None,
        *,
        tolerance: float = 1e-10,
        max_iterations: int = 50,
        max_attempts: int = 10,
        damping: float = 1e-10,
        max_step: float = 0.5,
        seed: int = 0,
    ) -> None:
        super().__init__(robot)
        kin = kinematics if kinematics is not None else RobotKinematics(robot)
        self.tolerance = float(tolerance)
        self.max_iterations = int(max_iterations)
        self.max_attempts = int(max_attempts)
        self.damping = float(damping)
        self.max_step = float(max_step)
        self.seed = int(seed)
        self.last_attempts = 0
        self.last_iterations = 0
        # The fixed-base model (base_link = universe) of the whole robot; the other leg stays at
        # zero and only this leg's columns of the Jacobian are used.  (pin.buildReducedModel
        # would be neater but trips over the URDF's joint/link name clash "l_knee".)
        self._model: pin.Model = kin.fixed_model
        self._data: pin.Data = self._model.createData()
        self._leg: dict[str, tuple[np.ndarray, np.ndarray, int]] = {}
        for side in SIDES:
            jids = [self._model.getJointId(side + j) for j in LEG_JOINTS]
            qi = np.array([self._model.idx_qs[j] for j in jids])
            vi = np.array([self._model.idx_vs[j] for j in jids])
            fid = self._model.getFrameId(side + "sole", pin.FrameType.BODY)
            self._leg[side] = (qi, vi, int(fid))
        h = min(0.55, 0.9 * robot.stand_trunk_height())
        self.default_seed = {s: stand_pose(robot, h)[:6].copy() for s in SIDES}

    def _attempt(self, side: str, target: pin.SE3, q0: np.ndarray) -> tuple[np.ndarray, float, int]:
        model, data = self._model, self._data
        qi, vi, fid = self._leg[side]
        lo, hi = self.lower[side], self.upper[side]
        q = np.clip(np.asarray(q0, dtype=float), lo, hi)
        qfull = np.zeros(model.nq)
        tol2 = self.tolerance * self.tolerance
        eye = np.eye(6)
        err2 = math.inf
        for it in range(self.max_iterations):
            qfull[qi] = q
            pin.forwardKinematics(model, data, qfull)
            M = pin.updateFramePlacement(model, data, fid)
            dM = M.actInv(target)
            e = pin.log6(dM).vector
            err2 = float(e @ e)
            if err2 < tol2:
                return q, math.sqrt(err2), it
            J = pin.computeFrameJacobian(model, data, qfull, fid, pin.LOCAL)[:, vi]
            Je = -pin.Jlog6(dM.inverse()) @ J
            lam = self.damping + 1e-3 * err2
            dq = -Je.T @ np.linalg.solve(Je @ Je.T + lam * eye, e)
            n = float(np.max(np.abs(dq)))
            if n > self.max_step:
                dq *= self.max_step / n
            q = np.clip(q + dq, lo, hi)
        return q, math.sqrt(err2), self.max_iterations

    def solve(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        R, p = _as_target(side, R, p)
        self._reach_check(side, R, p)
        target = pin.SE3(R, p)
        lo, hi = self.lower[side], self.upper[side]
        rng: np.random.Generator | None = None
        best: tuple[float, np.ndarray | None] = (math.inf, None)
        q0 = self.default_seed[side] if q_seed is None else np.asarray(q_seed, dtype=float)
        total_it = 0
        for attempt in range(self.max_attempts):
            if attempt > 0:
                if rng is None:
                    rng = np.random.default_rng(self.seed)
                q0 = rng.uniform(lo, hi)
                q0[3] = rng.uniform(max(lo[3], 0.05), hi[3])  # bent-forward knee branch
            q, err, it = self._attempt(side, target, q0)
            total_it += it
            if err < self.tolerance:
                self.last_attempts = attempt + 1
                self.last_iterations = total_it
                return q
            if err < best[0]:
                best = (err, q)
        self.last_attempts = self.max_attempts
        self.last_iterations = total_it
        q_best = best[1]
        at_limit = [
            f"{side}{LEG_JOINTS[i]}"
            for i in range(6)
            if q_best is not None and (abs(q_best[i] - lo[i]) < 1e-6 or abs(q_best[i] - hi[i]) < 1e-6)
        ]
        raise IKError(
            f"{_fmt_target(side, p)}: no solution within the joint limits after {self.max_attempts} "
            f"attempts (best SE(3) residual {best[0]:.3e}; joints at a limit: {at_limit or 'none'})"
        )

    def solve_many(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        """Sequential solves, each warm-started from the previous solution (trajectories)."""
        R, p = _as_targets(side, R, p)
        out = np.empty((len(p), 6))
        seed = q_seed
        for k in range(len(p)):
            try:
                out[k] = self.solve(side, R[k], p[k], seed)
            except IKError as err:
                raise IKError(f"sample {k} of {len(p)}: {err}") from None
            seed = out[k]
        return out

    def refine(self, side: str, R: np.ndarray, p: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """One local DLS run from ``q0`` (no restarts); returns the best iterate."""
        q, _, _ = self._attempt(side, pin.SE3(np.asarray(R, float), np.asarray(p, float)), q0)
        return q
