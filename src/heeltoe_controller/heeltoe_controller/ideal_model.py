"""An ideal three-mass-model world behind the same seam as the sim backend.

``reset() -> Observation``, ``step(command) -> Observation``, ``push(force)`` (refused: a
kinematic world cannot be pushed), ``close()`` (:class:`heeltoe_sim.backend_protocol.Backend`): the
controller core runs against it exactly as against PyBullet, without PyBullet
(:mod:`heeltoe_walk.ideal_episode` is the closed loop).

What it does per step (Δt):

* applies the commanded joints exactly (kinematic servo: q = command.position,
  dq = command.velocity, reached at the next observation);
* places the robot by the plan's contact schedule: the planned support foot (at plan time
  τ = t - walk_start) sits exactly at its planned pose, ``T_odom_base = T_odom_sole,plan ∘
  leg_fk(q_sup)⁻¹`` (a kinematic world has no other way to know where the feet are; with exact
  IK the swing foot then lands where planned too);
* computes the three-mass ZMP (eq. 2.3-2.4) of the resulting trunk and foot-mass motion with
  central second differences ``ẍ_{k-1} = (x_k - 2 x_{k-1} + x_{k-2}) / Δt²`` -- the same
  operator the reference uses, so an uncorrected plan reproduces its model ZMP exactly.  The
  ZMP at t_{k-1} is what the observation at t_k reports (a one-tick sensor delay; the sim's
  force-torque reading likewise integrates the last physics step).  A one-sided difference
  without delay would ring for three ticks at every acceleration jump of the plan (swing-foot
  touch-down);
* reports it through synthetic ankle wrenches consistent with it: the total ground reaction
  ``f = Σ m_i (p̈_i + g e_z)`` is split over the feet in contact (double support: by the ZMP's
  position between the feet; a foot whose share is below ``min_foot_load`` sheds it), each
  loaded foot's centre of pressure c_i is chosen with ``Σ w_i c_i = p_reported``, and its wrench
  about the ankle a_i is ``(f_i, (c_i - a_i) × f_i)`` rotated into the ankle frame.  So the
  controller's measured-ZMP path (transform, per-foot CoP, F_z weighting) is exercised and
  returns ``p_reported`` exactly whenever a foot is loaded;
* ``p_reported = p_true + zmp_bias + N(0, zmp_noise_std²)`` (sensor errors), and
  ``trunk_com_offset`` moves the true trunk mass (a model error the controller does not know).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from heeltoe_controller.preview_control import three_mass_zmp
from heeltoe_controller.reference import ReferenceTrajectory
from heeltoe_controller.reference_grid import ReferenceGrid
from heeltoe_model.robot import GRAVITY, RobotParams
from heeltoe_model.rotations import quat_from_matrix
from heeltoe_msgs_py.contract import SIDES
from heeltoe_msgs_py.types import JointCommand, Observation, Wrench


class IdealModelError(ValueError):
    """Bad input to the ideal world (the message names the value and the limit)."""


class IdealThreeMassWorld:
    """See the module docstring.

    Args:
        robot: the robot (masses, geometry).
        reference: the plan (contact schedule and planned support-foot poses).
        dt: step Δt [s] (the control period).
        walk_start: time [s] at which the controller starts the walk (plan time 0); set it
            later with :meth:`start_walk`.
        zmp_bias: (2,) constant offset of the reported ZMP [m].
        zmp_noise_std: standard deviation of white noise on the reported ZMP [m].
        trunk_com_offset: (3,) true trunk COM relative to base_link [m] (default: the robot's).
        min_foot_load: a foot carrying less than this [N] in double support sheds its load.
        seed: noise seed.
    """

    def __init__(
        self,
        robot: RobotParams,
        reference: ReferenceTrajectory,
        dt: float,
        *,
        walk_start: float = 0.0,
        zmp_bias: tuple[float, float] | np.ndarray = (0.0, 0.0),
        zmp_noise_std: float = 0.0,
        trunk_com_offset: tuple[float, float, float] | np.ndarray | None = None,
        min_foot_load: float = 50.0,
        seed: int = 0,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise IdealModelError(f"dt = {dt} s must be a finite number > 0")
        if not (math.isfinite(zmp_noise_std) and zmp_noise_std >= 0.0):
            raise IdealModelError(f"zmp_noise_std = {zmp_noise_std} m must be >= 0")
        self.robot = robot
        self.reference = reference
        self.dt = float(dt)
        self.walk_start = float(walk_start)
        self.zmp_bias = np.asarray(zmp_bias, dtype=float).reshape(2)
        self.zmp_noise_std = float(zmp_noise_std)
        off = robot.trunk_com_offset if trunk_com_offset is None else trunk_com_offset
        self.trunk_com_offset = np.asarray(off, dtype=float).reshape(3)
        self.min_foot_load = float(min_foot_load)
        self._seed = int(seed)
        self._fk = reference.kinematics.geometry.fk  # type: ignore[attr-defined]
        self._grid = reference.grid(self.dt, pad_steps=2)
        self.t = 0.0
        self.true_zmp = np.zeros(2)  # three-mass ZMP at time ``true_zmp_time`` [m]
        self.true_zmp_time = 0.0  # [s] = t - Δt (one-tick delay), 0 at reset
        self.reported_zmp = np.zeros(2)

    # ---- seam --------------------------------------------------------------------------------
    def reset(self) -> Observation:
        """Stand at the plan's first sample at t = 0, at rest."""
        self._rng = np.random.default_rng(self._seed)
        self.t = 0.0
        self._hist: list[np.ndarray] = []
        q = self._grid.q[0].copy()
        return self._observe(q, np.zeros(12), first=True)

    def step(self, command: JointCommand) -> Observation:
        """Advance Δt with the joints at ``command`` exactly."""
        q = np.asarray(command.position, dtype=float)
        dq = np.asarray(command.velocity, dtype=float)
        if q.shape != (12,) or dq.shape != (12,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
            raise IdealModelError(f"command must be 12 finite positions and velocities, got {q} / {dq}")
        self.t += self.dt
        return self._observe(q.copy(), dq.copy())

    def push(self, force_xyz: Sequence[float] | np.ndarray) -> None:
        """Refused: the world places the robot by the plan's contact schedule, a force cannot move it."""
        raise IdealModelError(f"push {np.asarray(force_xyz, dtype=float).tolist()} N: the ideal world is kinematic "
                              "(placed by the plan's contact schedule) and cannot be pushed")

    def close(self) -> None:
        self._hist = []

    @property
    def reference_grid(self) -> ReferenceGrid:
        """The plan sampled at Δt that the world anchors on (contact schedule, support-foot poses, ZMP)."""
        return self._grid

    def start_walk(self, t: float) -> None:
        """The controller starts the walk at ``t`` [s] (plan time 0)."""
        self.walk_start = float(t)

    # ---- internals ---------------------------------------------------------------------------
    def _plan_tick(self, t: float) -> int:
        k = int(round((t - self.walk_start) / self.dt))
        return max(0, min(k, self._grid.n_plan - 1))

    def _observe(self, q: np.ndarray, dq: np.ndarray, first: bool = False) -> Observation:
        g, r, dt = self._grid, self.robot, self.dt
        k = self._plan_tick(self.t)
        sup = int(g.support[k])
        R_fk, p_fk = {}, {}
        for i, side in enumerate(SIDES):
            R_fk[i], p_fk[i] = self._fk(side, q[6 * i : 6 * i + 6])
        R_base = g.sole_R[k, sup] @ R_fk[sup].T
        p_base = g.sole_p[k, sup] - R_base @ p_fk[sup]
        sole_R = [R_base @ R_fk[i] for i in range(2)]
        sole_p = [R_base @ p_fk[i] + p_base for i in range(2)]
        ankle = [sole_p[i] + r.ankle_height * sole_R[i][:, 2] for i in range(2)]
        trunk_mass = p_base + R_base @ self.trunk_com_offset
        x = np.concatenate([trunk_mass, ankle[0], ankle[1], p_base])  # (12,)
        if first:
            self._hist = [x, x]
        self._hist.append(x)
        self._hist = self._hist[-3:]
        h0, h1, h2 = self._hist[-1], self._hist[-2], self._hist[-3]
        acc = (h0 - 2.0 * h1 + h2) / (dt * dt)  # at t - Δt
        vel = (1.5 * h0 - 2.0 * h1 + 0.5 * h2) / dt  # at t
        a_trunk, a_feet = acc[0:3], acc[3:9].reshape(2, 3)
        p_feet = h1[3:9].reshape(2, 3)  # foot masses at t - Δt
        zmp = three_mass_zmp(r.trunk_mass, r.leg_mass, h1[0:3], a_trunk, p_feet, a_feet)
        self.true_zmp = zmp
        self.true_zmp_time = max(self.t - dt, 0.0) if not first else self.t
        k_zmp = self._plan_tick(self.true_zmp_time)
        noise = self._rng.normal(0.0, self.zmp_noise_std, 2) if self.zmp_noise_std > 0.0 else np.zeros(2)
        rep = zmp + self.zmp_bias + noise
        self.reported_zmp = rep
        # total ground reaction f = Σ m_i (p̈_i + g e_z)
        gvec = np.array([0.0, 0.0, GRAVITY])
        f_total = r.trunk_mass * (a_trunk + gvec) + r.leg_mass * (a_feet[0] + gvec) + r.leg_mass * (a_feet[1] + gvec)
        weights = self._load_split(g.contact[k_zmp], p_feet[:, :2], zmp, float(f_total[2]))
        wrenches = []
        cops = {}
        for i in range(2):
            f_i = weights[i] * f_total
            if weights[i] > 0.0:
                c = np.array([rep[0], rep[1], 0.0])  # one loaded foot: its CoP is the ZMP
                if weights[1 - i] > 0.0:  # both: shift the foot centres by a common residual
                    centre = p_feet[:, :2]
                    resid = rep - (weights[0] * centre[0] + weights[1] * centre[1])
                    c = np.array([centre[i, 0] + resid[0], centre[i, 1] + resid[1], 0.0])
                cops[SIDES[i]] = c[None, :]
                tau_i = np.cross(c - ankle[i], f_i)
            else:
                tau_i = np.zeros(3)
            Ra = sole_R[i]
            wrenches.append(Wrench(force=Ra.T @ f_i, torque=Ra.T @ tau_i))
        quat = quat_from_matrix(R_base)
        imu_acc = R_base.T @ (acc[9:12] + gvec)  # (one tick old, like the ZMP)
        sole_pose = {
            SIDES[i]: np.array([sole_p[i][0], sole_p[i][1], sole_p[i][2], math.atan2(-sole_R[i][2, 0], sole_R[i][2, 2])])
            for i in range(2)
        }
        return Observation(
            t=self.t,
            q=q,
            dq=dq,
            tau=np.zeros(12),
            wrench_l=wrenches[0],
            wrench_r=wrenches[1],
            imu_orientation=quat.copy(),
            imu_angular_velocity=np.zeros(3),
            imu_linear_acceleration=imu_acc,
            base_position=p_base.copy(),
            base_orientation=quat,
            base_linear_velocity=vel[9:12].copy(),
            base_angular_velocity=np.zeros(3),
            contact_points=cops,
            sole_pose=sole_pose,
        )

    def _load_split(self, contact: np.ndarray, centres: np.ndarray, zmp: np.ndarray, fz: float) -> np.ndarray:
        """Load fractions (2,) of the feet; see the module docstring."""
        c = np.asarray(contact, dtype=bool)
        if c[0] and c[1]:
            seg = centres[1] - centres[0]
            L2 = float(seg @ seg)
            lam = 0.5 if L2 < 1e-12 else float(np.clip((zmp - centres[0]) @ seg / L2, 0.0, 1.0))
            w = np.array([1.0 - lam, lam])
            for i in range(2):
                if w[i] * fz < self.min_foot_load:
                    w = np.zeros(2)
                    w[1 - i] = 1.0
                    break
            return w
        if c[0] or c[1]:
            return np.array([1.0, 0.0]) if c[0] else np.array([0.0, 1.0])
        # no planned contact (should not happen): the nearer foot carries the robot
        d = np.linalg.norm(centres - zmp[None, :], axis=1)
        return np.array([1.0, 0.0]) if d[0] <= d[1] else np.array([0.0, 1.0])
