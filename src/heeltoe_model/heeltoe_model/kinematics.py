"""Robot kinematics on the generated URDF: frame poses, leg FK, Jacobians, COM, whole-body ZMP.

Two layers, one robot:

* :class:`LegGeometry` -- the closed-form forward kinematics and Jacobian of one 6-DoF leg in
  plain ``math``/numpy (no Pinocchio), for the controller's hot path and the vectorised planner.
  The chain is the one :func:`heeltoe_model.robot.generate_urdf` writes::

      T_base_sole(q) = Trans(h_s) Rz(q1) Rx(q2) Ry(q3) Trans(0, 0, -l_t) Ry(q4)
                       Trans(0, 0, -l_s) Ry(q5) Rx(q6) Trans(0, 0, -a_h)

  with ``q = [hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll]`` [rad], the hip point
  ``h_s = (0, ±w_hip/2, 0)`` and the ankle height ``a_h`` [m].  Writing ``φ = q3 + q4 + q5``
  for the foot pitch, the sole pose in ``base_link`` is

      R = Rz(q1) Rx(q2) Ry(φ) Rx(q6)
      p = h_s + Rz(q1) Rx(q2) [ -l_t sin q3 - l_s sin(q3 + q4) - a_h sin φ cos q6,
                                 a_h sin q6,
                                -l_t cos q3 - l_s cos(q3 + q4) - a_h cos φ cos q6 ]

  which, for ``q1 = q2 = q6 = 0`` and ``a_h = 0``, is the thesis' centre-of-foot eq. (2.7) with
  ``θ = -q`` (REP-103 pitch sign) -- see :func:`heeltoe_model.robot.thesis_sagittal_fk`.
* :class:`RobotKinematics` -- a Pinocchio model of the URDF with a free-flyer base, for frame
  poses in ``odom``, frame Jacobians, the total COM and the multi-body ZMP of a planned motion
  (:meth:`RobotKinematics.whole_body_zmp`), which the planner uses to report the three-mass
  model's error (eq. 2.1-2.2 vs eq. 2.3-2.4).

Quaternions are (x, y, z, w) everywhere (heeltoe's convention).  Pinocchio's free-flyer
configuration is ``[x, y, z, qx, qy, qz, qw, joints...]`` -- the same order -- so no conversion is
needed there; rotation matrices of (x, y, z, w) quaternions come from
:func:`heeltoe_model.rotations.rotation_matrix_from_quat`, and anything that needs
``pin.Quaternion(w, x, y, z)`` (w first) must go through
:func:`heeltoe_model.rotations.quat_xyzw_to_wxyz`.

This module holds :class:`RobotKinematics`; :class:`LegGeometry` and :class:`KinematicsError` live in
:mod:`heeltoe_model.leg_geometry`, the rotation helpers in :mod:`heeltoe_model.rotations`, the
batched centroidal momentum and the ZMP from its rate in :mod:`heeltoe_model.centroidal`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
import pinocchio as pin

from heeltoe_model.centroidal import TreeBody, build_centroidal_tree, zmp_from_momentum_rate
from heeltoe_model.joints import JOINT_NAMES, LEG_FRAMES, SIDES
from heeltoe_model.leg_geometry import ArrayLike, KinematicsError, LegGeometry, _as_array, _as_batch, _check_side
from heeltoe_model.robot import RobotParams, urdf_path_for
from heeltoe_model.rotations import rotation_matrices_from_quat
from heeltoe_model.whole_body_zmp import WholeBodyZmp, continuous_quaternions, omega_from_quat_rate


class RobotKinematics:
    """Pinocchio model of ``urdf_path_for(robot)`` with a free-flyer base (nq = 19, nv = 18).

    Joint vectors ``q12`` are in :data:`heeltoe_msgs_py.contract.JOINT_NAMES` order; the base
    pose is ``base_pos`` (3,) [m] and ``base_quat`` (4,) (x, y, z, w) of base_link in odom.
    """

    def __init__(self, robot: RobotParams) -> None:
        self.robot = robot
        self.urdf_path = urdf_path_for(robot)
        self.model: pin.Model = pin.buildModelFromUrdf(str(self.urdf_path), pin.JointModelFreeFlyer())
        self.data: pin.Data = self.model.createData()
        # fixed-base model (base_link = universe) for leg quantities relative to the base
        self.fixed_model: pin.Model = pin.buildModelFromUrdf(str(self.urdf_path))
        self.fixed_data: pin.Data = self.fixed_model.createData()
        self.geometry = LegGeometry.from_robot(robot)
        self.total_mass = float(pin.computeTotalMass(self.model))
        # q index (in the 19-vector) and v index (18) of each of the 12 joints
        self._q_index = np.array([self.model.idx_qs[self.model.getJointId(n)] for n in JOINT_NAMES])
        self._v_index = np.array([self.model.idx_vs[self.model.getJointId(n)] for n in JOINT_NAMES])
        self._fq_index = np.array(
            [self.fixed_model.idx_qs[self.fixed_model.getJointId(n)] for n in JOINT_NAMES]
        )
        self._fv_index = np.array(
            [self.fixed_model.idx_vs[self.fixed_model.getJointId(n)] for n in JOINT_NAMES]
        )
        if min(self.model.getJointId(n) for n in JOINT_NAMES) >= self.model.njoints:
            raise KinematicsError(f"URDF {self.urdf_path} lacks the joints {JOINT_NAMES}")
        self.frame_names: tuple[str, ...] = ("base_link",) + tuple(s + f for s in SIDES for f in LEG_FRAMES)
        self._frame_ids = {name: self._body_frame_id(self.model, name) for name in self.frame_names}
        self._fixed_sole_ids = {s: self._body_frame_id(self.fixed_model, s + "sole") for s in SIDES}
        # the bodies in tree order for heeltoe_model.centroidal.centroidal_batched, or None if a joint is
        # not a revolute joint about a frame axis named in JOINT_NAMES (nor the free flyer at the
        # root): whole_body_zmp then calls Pinocchio per sample
        self._tree: list[TreeBody] | None = build_centroidal_tree(self.model)

    @staticmethod
    def _body_frame_id(model: pin.Model, name: str) -> int:
        # 'l_knee' names both a joint frame and the link frame: ask for the link (BODY).
        fid = model.getFrameId(name, pin.FrameType.BODY)
        if fid >= model.nframes:
            raise KinematicsError(f"frame {name!r} is not a link of the URDF")
        return int(fid)

    # ---- configurations ------------------------------------------------------------------
    def configuration(self, base_pos: ArrayLike, base_quat: ArrayLike, q12: ArrayLike) -> np.ndarray:
        """Pinocchio configuration (19,) ``[x, y, z, qx, qy, qz, qw, q(JOINT_NAMES order)]``."""
        pos = _as_array("base_pos", base_pos, (3,))
        quat = _as_array("base_quat", base_quat, (4,))
        norm = float(np.linalg.norm(quat))
        if norm < 1e-9:
            raise KinematicsError(f"base_quat = {quat.tolist()} has zero norm")
        q = np.empty(self.model.nq)
        q[:3] = pos
        q[3:7] = quat / norm  # free-flyer order is x, y, z, w: heeltoe's order
        q[self._q_index] = _as_array("q12", q12, (12,))
        return q

    def leg_slice(self, side: str) -> slice:
        """Indices of ``side``'s six joints in a 12-vector (JOINT_NAMES order)."""
        return slice(0, 6) if _check_side(side) == "l_" else slice(6, 12)

    def leg_joint_limits(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper limits [rad] of ``side``'s six joints."""
        lo, hi = self.robot.joint_position_bounds()
        sl = self.leg_slice(side)
        return lo[sl], hi[sl]

    # ---- frames in odom ------------------------------------------------------------------
    def frame_id(self, frame: str) -> int:
        try:
            return self._frame_ids[frame]
        except KeyError:
            raise KinematicsError(f"frame {frame!r} must be one of {self.frame_names}") from None

    def frame_poses(
        self,
        base_pos: ArrayLike,
        base_quat: ArrayLike,
        q12: ArrayLike,
        frames: Iterable[str] | None = None,
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Poses ``{frame: (R (3x3), p (3,) [m])}`` in odom of the named link frames."""
        names = tuple(frames) if frames is not None else self.frame_names
        ids = [self.frame_id(n) for n in names]
        pin.framesForwardKinematics(self.model, self.data, self.configuration(base_pos, base_quat, q12))
        out = {}
        for name, fid in zip(names, ids):
            M = self.data.oMf[fid]
            out[name] = (M.rotation.copy(), M.translation.copy())
        return out

    def frame_pose(
        self, frame: str, base_pos: ArrayLike, base_quat: ArrayLike, q12: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray]:
        """Pose (R, p [m]) of one link frame in odom."""
        return self.frame_poses(base_pos, base_quat, q12, (frame,))[frame]

    def frame_jacobian(
        self,
        frame: str,
        base_pos: ArrayLike,
        base_quat: ArrayLike,
        q12: ArrayLike,
        reference: pin.ReferenceFrame = pin.LOCAL_WORLD_ALIGNED,
    ) -> np.ndarray:
        """(6, 18) frame Jacobian ``[v; ω]`` of ``frame`` w.r.t. the free-flyer velocity.

        Columns 0-5 are the base twist (Pinocchio's free-flyer velocity, in the base frame),
        columns 6-17 the joint rates in Pinocchio's joint order (= JOINT_NAMES order here,
        see :attr:`joint_v_index`).
        """
        q = self.configuration(base_pos, base_quat, q12)
        return pin.computeFrameJacobian(self.model, self.data, q, self.frame_id(frame), reference).copy()

    @property
    def joint_v_index(self) -> np.ndarray:
        """Velocity index (in nv = 18) of each joint in JOINT_NAMES order."""
        return self._v_index.copy()

    def com(self, base_pos: ArrayLike, base_quat: ArrayLike, q12: ArrayLike) -> np.ndarray:
        """Total centre of mass (3,) [m] in odom."""
        return pin.centerOfMass(self.model, self.data, self.configuration(base_pos, base_quat, q12)).copy()

    # ---- one leg relative to base_link ----------------------------------------------------
    def leg_fk(self, side: str, q6: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Pose (R (3x3), p (3,) [m]) of ``<side>sole`` in base_link -- closed form, fast."""
        return self.geometry.fk(_check_side(side), q6)

    def leg_fk_many(self, side: str, q6: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`leg_fk` for (N, 6) joints: (R (N,3,3), p (N,3))."""
        return self.geometry.fk_many(side, q6)

    def _fixed_q(self, side: str, q6: ArrayLike) -> np.ndarray:
        q12 = np.zeros(12)
        q12[self.leg_slice(side)] = _as_array("q6", q6, (6,))
        q = np.zeros(self.fixed_model.nq)
        q[self._fq_index] = q12
        return q

    def leg_fk_pinocchio(self, side: str, q6: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Pose of ``<side>sole`` in base_link from Pinocchio (reference for :meth:`leg_fk`)."""
        q = self._fixed_q(side, q6)
        fid = self._fixed_sole_ids[side]
        pin.forwardKinematics(self.fixed_model, self.fixed_data, q)
        M = pin.updateFramePlacement(self.fixed_model, self.fixed_data, fid)
        return M.rotation.copy(), M.translation.copy()

    def leg_jacobian(self, side: str, q6: ArrayLike) -> np.ndarray:
        """(6, 6) Pinocchio Jacobian of ``<side>sole`` relative to base_link (eq. 6.12).

        ``LOCAL_WORLD_ALIGNED`` on the fixed-base model: rows ``[v; ω]`` of the sole origin in
        base_link axes, columns the six leg joints [hip_yaw .. ankle_roll].
        """
        q = self._fixed_q(side, q6)
        J = pin.computeFrameJacobian(
            self.fixed_model, self.fixed_data, q, self._fixed_sole_ids[side], pin.LOCAL_WORLD_ALIGNED
        )
        return J[:, self._fv_index[self.leg_slice(side)]].copy()

    def leg_jacobian_many(self, side: str, q6: ArrayLike) -> np.ndarray:
        """Vectorised closed-form :meth:`leg_jacobian` (N, 6, 6); equals Pinocchio's."""
        return self.geometry.jacobian_many(side, q6)

    # ---- whole-body ZMP --------------------------------------------------------------------
    def whole_body_zmp(
        self, t: ArrayLike, base_pos: ArrayLike, base_quat: ArrayLike, q: ArrayLike, *, per_sample: bool = False
    ) -> np.ndarray:
        """Multi-body ZMP (N, 2) [m] on the ground z = 0 of a sampled motion.

        The contact wrench must balance gravity and the rate of change of the centroidal
        momentum: with total mass ``M``, COM ``c``, and angular momentum about the COM ``L``,

            f   = M (c̈ + g e_z)
            τ_O = c × f + L̇                     (moment of the contact forces about odom)

        and the ZMP is where the horizontal moment vanishes, ``x = -τ_O,y / f_z``,
        ``y = τ_O,x / f_z``:

            x_zmp = (M c_x (c̈_z + g) - M c_z c̈_x - L̇_y) / (M (c̈_z + g))
            y_zmp = (M c_y (c̈_z + g) - M c_z c̈_y + L̇_x) / (M (c̈_z + g))

        This is eq. (2.1)-(2.2) for all bodies of the URDF including their rotational inertia
        (for point masses ``L̇ = Σ m_i (r_i - c) × r̈_i`` turns it into eq. (2.1) exactly).

        Numerics: ``c`` and ``L`` are the centroidal momentum of the URDF's kinematic tree for
        all samples at once (:meth:`centroidal_many`: a forward pass over the joints on (N, 3)
        arrays; it equals Pinocchio's ``computeCentroidalMomentum`` sample by sample to
        rounding, ~1e-15); the velocities it needs are second-order central differences of the
        samples (joints: ``np.gradient``; base: ``ṗ`` and ``ω_odom = 2 vec(q̇ ⊗ q̄)``), and
        ``c̈``, ``L̇`` are again central differences in time.  ``per_sample=True``: one Pinocchio
        ``computeCentroidalMomentum`` call per sample (the code this replaced, ~20x slower;
        kept as the reference of the tests and the bench).

        Args:
            t: sample times (N,) [s], strictly increasing, N >= 3.
            base_pos: base_link positions in odom (N, 3) [m].
            base_quat: base_link orientations in odom (N, 4) (x, y, z, w).
            q: joint angles (N, 12) [rad] in JOINT_NAMES order.
        """
        t, quat = self._check_grid(t, base_quat)
        pos = _as_batch("base_pos", base_pos, (3,))
        qj = _as_batch("q", q, (12,))
        n = t.size
        if pos.shape[0] != n or quat.shape[0] != n or qj.shape[0] != n:
            raise KinematicsError(
                f"t, base_pos, base_quat, q have {n}, {pos.shape[0]}, {quat.shape[0]}, {qj.shape[0]} samples"
            )
        if not per_sample and self._tree is not None:
            return WholeBodyZmp(self._tree, self.total_mass, t, quat)(pos, qj)
        # hemisphere continuity so that the finite differences of q are meaningful
        quat = continuous_quaternions(quat)
        dpos = np.gradient(pos, t, axis=0, edge_order=2)
        dquat = np.gradient(quat, t, axis=0, edge_order=2)
        dqj = np.gradient(qj, t, axis=0, edge_order=2)
        omega_odom = omega_from_quat_rate(quat, dquat)
        com, ang = self._centroidal_per_sample(pos, quat, qj, dpos, omega_odom, dqj)
        ddc = np.gradient(np.gradient(com, t, axis=0, edge_order=2), t, axis=0, edge_order=2)
        dL: np.ndarray = np.gradient(ang, t, axis=0, edge_order=2)
        return zmp_from_momentum_rate(self.total_mass, com, ddc, dL)

    @staticmethod
    def _check_grid(t: ArrayLike, base_quat: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 3:
            raise KinematicsError(f"t has shape {t.shape}; need (N,) with N >= 3")
        if not np.all(np.diff(t) > 0.0):
            raise KinematicsError("t must be strictly increasing")
        return t, _as_batch("base_quat", base_quat, (4,))

    def whole_body_zmp_evaluator(self, t: ArrayLike, base_quat: ArrayLike) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """``f(base_pos, q)`` = :meth:`whole_body_zmp` ``(t, base_pos, base_quat, q)`` (bit-identical)
        for many motions on one grid ``t`` with one orientation ``base_quat``: what depends on
        those only is computed once (:class:`heeltoe_model.whole_body_zmp.WholeBodyZmp`)."""
        t, quat = self._check_grid(t, base_quat)
        if quat.shape[0] != t.size:
            raise KinematicsError(f"t and base_quat have {t.size} and {quat.shape[0]} samples")
        if self._tree is None:
            return lambda pos, q: self.whole_body_zmp(t, pos, quat, q)
        wb = WholeBodyZmp(self._tree, self.total_mass, t, quat)

        def evaluate(base_pos: np.ndarray, q: np.ndarray) -> np.ndarray:
            return wb(_as_batch("base_pos", base_pos, (3,)), _as_batch("q", q, (12,)))

        return evaluate

    def _centroidal_per_sample(
        self, pos: np.ndarray, quat: np.ndarray, qj: np.ndarray, dpos: np.ndarray, omega_odom: np.ndarray, dqj: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """COM (N, 3) [m] and angular momentum about it (N, 3) [kg m²/s] of each sample by one Pinocchio
        ``computeCentroidalMomentum`` call per sample (``whole_body_zmp(per_sample=True)``)."""
        n = pos.shape[0]
        com = np.empty((n, 3))
        ang = np.empty((n, 3))
        model, data = self.model, self.data
        # every sample's configuration and velocity at once (the same arithmetic as one
        # rotation_matrix_from_quat(q).T @ v per sample, element for element), then one
        # Pinocchio call per sample
        qfull = np.empty((n, model.nq))
        vfull = np.empty((n, model.nv))
        qfull[:, :3] = pos
        qfull[:, 3:7] = quat
        qfull[:, self._q_index] = qj
        R = rotation_matrices_from_quat(quat)
        for col, vec in ((0, dpos), (3, omega_odom)):
            for i in range(3):  # (Rᵀ v)_i = R_0i v_0 + R_1i v_1 + R_2i v_2
                vfull[:, col + i] = R[:, 0, i] * vec[:, 0] + R[:, 1, i] * vec[:, 1] + R[:, 2, i] * vec[:, 2]
        vfull[:, self._v_index] = dqj
        centroidal, com0 = pin.computeCentroidalMomentum, data.com  # data.com: a live view of Pinocchio's vector
        for k in range(n):
            ang[k] = centroidal(model, data, qfull[k], vfull[k]).angular
            com[k] = com0[0]
        return com, ang




def whole_body_zmp_evaluator(kin: object, t: np.ndarray, base_quat: np.ndarray) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``f(base_pos, q)``: ``kin``'s whole-body ZMP on the grid ``t`` with the orientations
    ``base_quat``: :meth:`RobotKinematics.whole_body_zmp_evaluator` for a :class:`RobotKinematics`,
    else (a stand-in with its own ``whole_body_zmp``, e.g. a test's) that method per call."""
    if isinstance(kin, RobotKinematics):
        return kin.whole_body_zmp_evaluator(t, base_quat)
    return lambda pos, q: kin.whole_body_zmp(t, pos, base_quat, q)  # type: ignore[attr-defined]


__all__ = ["RobotKinematics", "whole_body_zmp_evaluator"]
