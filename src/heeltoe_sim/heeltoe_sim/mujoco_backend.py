"""The MuJoCo world of heeltoe: the same robot, sensors, servo and interface as
:class:`heeltoe_sim.backend.PyBulletBackend`, on the ``mujoco`` engine (PyPI, 4.0.0).

Same seam: ``reset() / step(command) -> Observation / push / close`` and the ground-truth
helpers (the shared bookkeeping in :class:`heeltoe_sim.backend_base.BackendBase`), the same
generated URDF (:func:`heeltoe_model.robot.urdf_path_for`), the same
conventions (read the PyBullet module's docstring for the frames, the sensor conventions and the
servo timing; only what differs is written here).  No rclpy here.

Model
-----
* The URDF is loaded into an ``MjSpec`` (MuJoCo's URDF importer: the massless sole/toe/heel
  frames are fused into the foot, ``<dynamics damping>`` becomes the joint damping), then
  ``base_link`` gets a free joint, a ground plane (z = 0) is added, and each of the 12 joints a
  servo (below).  Integrator ``implicitfast``, ``timestep = 1 / (physics_rate_hz MJ_SUBSTEPS)``
  (``MJ_SUBSTEPS`` = 1: the 1 ms step of Bullet).
* Contact (what differs most from Bullet): MuJoCo's contacts are near-hard constraints whose
  reference acceleration ``a_ref = -b v - k r`` is set by ``solref = (timeconst, dampratio)``:
  ``k = 1 / (d_max timeconst dampratio)^2``, ``b = 2 / (d_max timeconst)``, per unit of the
  constraint's effective mass -- not a spring in N/m.  ``contact_stiffness`` k_c and
  ``contact_damping`` b_c per contact point are mapped with the mass each point carries
  standing, ``m_c = M / 8`` (4 corner points per foot, two feet): Bullet's point contact has
  ``ω = sqrt(k_c / m_c)`` and ``ζ = b_c / (2 sqrt(k_c m_c))`` (1e6 N/m, 2e4 N s/m: 316 rad/s, 3.16,
  over-damped); MuJoCo gets the stiffness term ``1 / (timeconst dampratio)^2 = 1 / (ζ / ω)^2``
  of the earlier mapping ``(1/ω, ζ)`` at ``dampratio = CONTACT_DAMPRATIO`` = 2.25:
  ``timeconst = ζ / (ω CONTACT_DAMPRATIO)`` (4.5 ms; 6.7 ms at the earlier 1.5; clamped to
  >= 2 timesteps, MuJoCo's
  stability limit).  Why not ``(1/ω, ζ)`` = (3.2 ms, 3.16): b = 631 /s removes a touching
  heel's velocity in ~1.6 ms, a hard impact (F_z spikes to 1300-1900 N, the pivots of the
  trunk estimator jump: it drifted ~1 mm per step in z); with the 4-substep PD servo the
  in-process walk fell in step 10 (docs/results.md, "MuJoCo").
  Impedance ``solimp = (d, d, 1 mm)``, constant, with ``d = 1 - 1/ζ²`` (0.9 at the defaults):
  MuJoCo's soft constraint satisfies ``a + d (b v + k r) = (1 - d) a_0``, so standing still
  (``a = v = 0``) a point of mass ``m_c`` carries ``m_c k d/(1 - d) r``: its static stiffness is
  ``m_c k d/(1-d) = m_c / ((1-d) (timeconst dampratio)²)`` (``k = d / (d_max timeconst
  dampratio)²``), which is Bullet's ``k_c = m_c ω²`` for ``1 - d = 1/ζ²`` (whatever
  ``CONTACT_DAMPRATIO``; the damping ``m_c b d/(1-d)`` is then ``CONTACT_DAMPRATIO`` x Bullet's
  ``b_c``).  The earlier ``(0.95, 0.99, 1 mm)`` was ~2x stiffer than Bullet at rest and ~10x at
  1 mm (``d`` rising with depth): standing it sank 0.045 mm (Bullet 0.108, the closed form
  ``M g / (8 k_c)`` 0.098, MuJoCo now 0.083), and at the end of toe-off the rear toe kept
  1-20 N (below the 20 N contact threshold) for ~10 ticks, which put the measured ZMP outside
  the stance foot's polygon (table 7.1 in process, nominal noise: ZMP inside 97.4 %, now
  99.6 %; the stance F_z's tick-to-tick RMS 44 -> 34 N, Bullet 65 N).  In general ``1 - d =
  1 / (ω timeconst dampratio)²`` (a clamped timeconst too); below ``SOLIMP_D_MIN`` (an
  under-damped Bullet mapping, ``ζ <= 1``: no such ``d``) it is ``SOLIMP_D_MIN``.
  ``CONTACT_DAMPRATIO`` = 2.25 (was 1.5; the stiffness term and ``d``, hence the static
  stiffness, are unchanged -- only the damping grows 1.5x, to 2.25x Bullet's ``b_c``): the heel
  strikes on a toe-up foot, i.e. on the heel EDGE's two box corners only, and the leg behind it
  is the stiff constraint servo, so at 1.5 the landing heel bounced: its F_z (tick mean) went
  41 -> 225 -> 19 -> 1 -> 1 -> 34 -> 9 -> 1 -> 2 -> 1 -> 102 N over the first 50 ms (Bullet's
  velocity-level, restitution-free contact: one tick off, then 68 -> 20 N and loaded).  In each
  unloaded tick (< 20 N) the measured ZMP is the stance foot's CoP alone, pinned at its
  front-inner corner 3 mm beyond the FK toe edge, the polygon the stance foot alone: ~50 ticks
  outside per walk, ZMP inside 97.7-97.9 % through the nodes (98.1 % with ideal sensors: the
  true ZMP leaves, not the noise).  More damping takes more of the impact energy out in the
  first contact: fewer unloaded ticks (docs/results.md, "Heel-strike bounce on MuJoCo"; it
  shortens the bounce, it does not remove it; 2.25 is the best of 1.5 / 2.25 / 3.0 / 4.0 on the
  node walk, all of 2.25-4.0 >= 98.3 % inside).  This is MuJoCo-only (Bullet's
  contact has no such rebound); the controller is unchanged.
  Friction: the foot's and the ground's μ are both ``foot_lateral_friction`` (MuJoCo takes the
  max of the pair, Bullet the product with the ground's 1.0), torsional =
  ``foot_spinning_friction`` (``condim = 4``), rolling 0; MuJoCo's friction is soft (a slow
  creep under a steady tangential load) where Bullet's friction anchors stick.
* Servo (``SERVO_CONSTRAINT``, the default): like Bullet's motor, a constraint solved together
  with the contacts -- a joint equality constraint per joint, ``q = c(t)``, ``solref =
  SERVO_SOLREF`` (4 ms, 1), its target moved every physics step to ``c = q_ref + (b/k) q̇_ref``
  (``b/k = 2 d_max timeconst dampratio^2``: the lead that makes the constraint's
  ``a_ref = -b q̇ - k (q - c)`` vanish on the ramp ``q_ref``, i.e. the feed-forward velocity).
  ``q_ref`` runs along the feed-forward into the command (``StepOptions.command_at_end``), as in Bullet.
  ``Observation.tau`` is the constraint's force (a saturated joint's: its motor torque).
* Effort bound (``EFFORT_BOUND``): a MuJoCo equality constraint has no force bound, so the
  servo clamps by an active set around each MuJoCo step: the step is taken with every joint's
  constraint active; if a joint's constraint force exceeded its URDF effort, the step is rolled
  back (``mj_getState`` / ``mj_setState`` of ``mjSTATE_INTEGRATION``, warm start included) and
  re-taken with the worst joint's equality off (``data.eq_active``) and its motor (the joint's
  actuator, force = ctrl, ``forcerange`` +-effort) at +-effort in the direction of the demand;
  repeated, one joint at a time, until no active joint is over its bound.  Every step starts
  again from the full constraint, so a joint leaves saturation as soon as its demand is back
  inside the bound: the saturating servo of Bullet's velocity-level motor with a maximum
  impulse.  (Releasing every violator at once chattered: the demands were computed with the
  other joints held, and two released joints at +-effort overshot, the 0.3 rad knee step of the
  tests rang at +-400 N m in all 12 joints; one at a time it settles in 8 ticks.)  Below the
  bound the step is today's, bit for bit (one ``mj_getState`` per step: the cost).  Table 7.1
  in process, nominal noise, 2026-12-25: the unbounded servo reached 2.48x effort on 8 of 17,300
  physics steps (both hips' pitch and roll, equal and opposite, at the toe-offs of steps 1-3:
  the closed double-support chain opening; the per-tick observation, the last step of each
  tick, peaked at 0.62x); the
  bound clamps 7 of them, the walk's figures move by <= 0.1 mm (15.4 / 10.1 -> 15.5 / 10.2 mm;
  these at ``CONTACT_DAMPRATIO`` 1.5; at 2.25: 9 steps clamped, 15.3 / 9.5 mm).
  Bullet's hip servos reach their bound too (1.0x).  ``EFFORT_BOUND = False`` (tests only): the
  unbounded servo.  Rejected options: the PD actuator below (bounded by ``forcerange`` but
  falls, t = 7.8 s, on the same walk with the estimator's ground correction, 80.6 / 42.9 mm);
  a lagged switch (saturate from the step after the violation) lets one step through over the
  bound.
* ``SERVO_CONSTRAINT = False`` is the earlier servo: a PD position actuator ``τ = k_p (q_ref -
  q) + k_v (q̇_ref - q̇)``, ``|τ| <= effort``, ``k_p = KP`` = 3e4 N m/rad, ``k_v = k_p T_servo``
  (implicit), which needs ``MJ_SUBSTEPS`` = 4 (a 1 ms step chatters) and is ~70x softer than
  Bullet's: its joints lag under load, touchdowns ring at ~25 Hz, and the walk falls
  (docs/results.md, "MuJoCo").  A stiffer PD (1e5-3e5 N m/rad) chatters on the contacts
  (explicit stiffness on the 0.5 kg links between the hip and ankle joints; 0.05 kg m² of
  armature stops it standing, not walking).
* F/T sensors: from ``data.contact`` of each foot geom with the ground, ``mj_contactForce``
  (in the contact frame, the force of geom 1 on geom 2), rotated to world axes, signed as ground
  on foot, summed about the ankle point and expressed in the ankle frame; the MEAN over the
  physics steps of the control period, as in Bullet.
* IMU and odometry: the free joint's state (``qvel[0:3]`` world-frame linear velocity of the
  base_link origin, ``qvel[3:6]`` angular velocity in base_link), the specific force by the same
  backward difference over the control period.

Determinism: MuJoCo is deterministic on one machine for the same inputs; ``reset()`` rebuilds
``MjData`` from the compiled model.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from heeltoe_model.robot import GRAVITY
from heeltoe_msgs_py.contract import JOINT_NAMES, SIDES
from heeltoe_msgs_py.types import JointCommand, Observation, Wrench
from heeltoe_sim.backend_base import (
    FIXED_BASE_CLEARANCE,
    SERVO_TIME_CONSTANT,
    BackendBase,
    SimError,
    add_wrench,
    foot_corner_points,
    ground_shift,
    pitch_of,
    servo_references,
    wrench_of,
)

KP = 3.0e4  # [N m/rad] position-servo stiffness
KV = KP * SERVO_TIME_CONSTANT  # [N m s/rad] its damping (implicit): k_v / k_p = T_servo
MJ_SUBSTEPS = 1  # MuJoCo steps per physics step (the PD actuator servo needs 4: a 1 ms step chatters)
SOLIMP_WIDTH = 0.001  # [m] solimp width (the impedance is constant: d_min = d_max, see "Contact")
SOLIMP_D_MIN = 0.5  # the contact impedance when Bullet's mapping is not over-damped (zeta <= 1)
CONTACT_POINTS_STANDING = 8  # 4 corner points per flat foot, two feet
SERVO_CONSTRAINT = True  # the servo as a joint equality constraint (see "Servo"); False: the PD actuator
SERVO_SOLREF = (0.004, 1.0)  # (timeconst [s], dampratio) of the servo constraint
SERVO_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
CONTACT_DAMPRATIO = 2.25  # MuJoCo dampratio of the foot contacts (see "Contact": damps the heel-strike bounce)
EFFORT_BOUND = True  # the constraint servo's |tau| <= effort (see "Servo"); False: unbounded (for tests)
_STATE_SIG = mujoco.mjtState.mjSTATE_INTEGRATION  # what a rolled-back servo step restores


def _quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.array([q[1], q[2], q[3], q[0]])


def _rot_from_wxyz(q: np.ndarray) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, dtype=float))
    return R.reshape(3, 3)


class MuJoCoBackend(BackendBase):
    """MuJoCo simulation of the heeltoe biped (see the module docstring); the constructor
    arguments are :class:`heeltoe_sim.backend.PyBulletBackend`'s (``gui`` is not supported)."""

    def _check_options(self, gui: bool, fixed_base: bool) -> None:
        if gui:
            raise SimError("gui = true: the MuJoCo backend runs headless only")
        if fixed_base:
            raise SimError("fixed_base: not supported by the MuJoCo backend")

    def _open(self, gui: bool) -> None:
        """The MuJoCo model of the robot (the data is made at :meth:`reset`)."""
        self._effort = np.array([self.robot.limit(n).effort for n in JOINT_NAMES])
        self._model = self._build_model()
        self._data: mujoco.MjData | None = None
        self._closed = False

    # ---- model --------------------------------------------------------------------------------
    def _build_model(self) -> mujoco.MjModel:
        spec = mujoco.MjSpec.from_file(self._urdf)
        spec.option.timestep = self.physics_dt / MJ_SUBSTEPS
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.gravity = [0.0, 0.0, -GRAVITY]
        r = self.robot
        base = spec.body("base_link")
        if base is None:
            raise SimError(f"URDF {self._urdf} has no base_link")
        if not self.fixed_base:
            base.add_freejoint(name="base_free")
        m_c = r.total_mass / CONTACT_POINTS_STANDING
        # MuJoCo's contact stiffness term 1 / (timeconst dampratio)^2 of the M/8 mapping (timeconst
        # sqrt(m_c / k), dampratio b / (2 sqrt(k m_c))), at the dampratio CONTACT_DAMPRATIO
        bullet_dampratio = self.contact_damping / (2.0 * math.sqrt(self.contact_stiffness * m_c))
        timeconst = math.sqrt(m_c / self.contact_stiffness) * bullet_dampratio / CONTACT_DAMPRATIO
        self.solref = (max(timeconst, 2.0 * self.physics_dt / MJ_SUBSTEPS), CONTACT_DAMPRATIO)
        # constant impedance d with (1 - d) (ω timeconst dampratio)² = 1: MuJoCo's static stiffness
        # per point is Bullet's k_c (d = 1 - 1/ζ² unless the timeconst was clamped)
        wtd = math.sqrt(self.contact_stiffness / m_c) * self.solref[0] * self.solref[1]
        d = min(0.9999, max(SOLIMP_D_MIN, 1.0 - 1.0 / wtd**2))
        self.solimp = (d, d, SOLIMP_WIDTH, 0.5, 2.0)
        friction = [r.foot_lateral_friction, r.foot_spinning_friction, r.foot_rolling_friction]
        spec.worldbody.add_geom(
            name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0], friction=friction,
            solref=list(self.solref), solimp=list(self.solimp), condim=4,
        )
        for side in SIDES:
            foot = spec.body(f"{side}ankle")
            if foot is None:
                raise SimError(f"URDF {self._urdf} has no {side}ankle link")
            for g in foot.geoms:
                g.friction = friction
                g.solref = list(self.solref)
                g.solimp = list(self.solimp)
                g.condim = 4
        for name in JOINT_NAMES:
            if spec.joint(name) is None:
                raise SimError(f"URDF {self._urdf} lacks joint {name}")
            act = spec.add_actuator(name=f"{name}_servo", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=KP, kv=KV)
            if SERVO_CONSTRAINT:  # the actuator becomes a torque motor (force = ctrl): 0, or +-effort when saturated
                act.gainprm[0] = 1.0
                act.biasprm[1:3] = 0.0
                eq = spec.add_equality(name=f"{name}_servo", type=mujoco.mjtEq.mjEQ_JOINT, objtype=mujoco.mjtObj.mjOBJ_JOINT)
                eq.name1 = name
                eq.solref = list(SERVO_SOLREF)
                eq.solimp = list(SERVO_SOLIMP)
            lim = r.limit(name).effort
            act.forcelimited = True
            act.forcerange = [-lim, lim]
            act.ctrllimited = False
        model = spec.compile()
        self._base_id = model.body("base_link").id
        self._ankle_id = {s: model.body(f"{s}ankle").id for s in SIDES}
        self._ground_geom = model.geom("ground").id
        self._foot_geoms = {s: {g for g in range(model.ngeom) if model.geom_bodyid[g] == self._ankle_id[s]} for s in SIDES}
        self._qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in JOINT_NAMES])
        self._dadr = np.array([model.jnt_dofadr[model.joint(n).id] for n in JOINT_NAMES])
        self._act = np.array([model.actuator(f"{n}_servo").id for n in JOINT_NAMES])
        self._servo_constraint = SERVO_CONSTRAINT
        if SERVO_CONSTRAINT:
            self._eq = np.array([model.equality(f"{n}_servo").id for n in JOINT_NAMES])
            tc, dr = SERVO_SOLREF
            self._eq_lead = 2.0 * SERVO_SOLIMP[1] * tc * dr * dr  # b / k of the constraint's reference acceleration
            self._bounded = EFFORT_BOUND
            self._state = np.zeros(mujoco.mj_stateSize(model, _STATE_SIG))
            self._eq_joint = np.full(model.neq, -1)  # equality id -> index in JOINT_NAMES
            self._eq_joint[self._eq] = np.arange(len(JOINT_NAMES))
        self._saturated = np.zeros(len(JOINT_NAMES), dtype=bool)
        self._tau = np.zeros(len(JOINT_NAMES))
        self._free = not self.fixed_base
        return model

    # ---- life cycle ---------------------------------------------------------------------------
    def reset(self, q: Sequence[float] | np.ndarray | None = None) -> Observation:
        """A fresh ``MjData`` with the robot in ``q`` (default: the stand pose), placed with its
        lowest foot corner on z = 0 and the soles' midpoint at the origin, gravity ramped up
        over ``SETTLE_RAMP`` and held ``SETTLE_HOLD``, then t = 0 (as PyBullet's reset)."""
        self._require_open()
        q0 = self._reset_q(q)
        m = self._model
        d = mujoco.MjData(m)
        self._data = d
        d.qpos[self._qadr] = q0
        if self._free:
            d.qpos[0:3] = [0.0, 0.0, self.robot.stand_trunk_height()]
            d.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
        mujoco.mj_kinematics(m, d)
        self._place_on_ground(FIXED_BASE_CLEARANCE if self.fixed_base else 0.0)
        n_ramp, n_hold = self._reset_hold(q0)
        self._saturated[:] = False
        self._tau = np.zeros(len(JOINT_NAMES))
        for i in range(1, n_ramp + n_hold + 1):
            m.opt.gravity[:] = [0.0, 0.0, -GRAVITY * min(1.0, i / n_ramp)]
            self._servo(q0, np.zeros(len(JOINT_NAMES)))
            self._physics_step()
        return self._settled()

    def close(self) -> None:
        self._closed = True
        self._data = None

    # ---- stepping -----------------------------------------------------------------------------
    def step(self, command: JointCommand | None = None) -> Observation:
        """Apply ``command`` (``None``: hold the last valid one) and advance one control period."""
        d = self._require_world()
        if command is not None:
            self._hold = self.validate_command(command)
        T = self.control_period
        q_cmd, slope = self._hold.position, self._hold.velocity
        start = q_cmd - slope * T
        acc = np.zeros(12)
        refs = servo_references(start, slope, self.substeps, self.physics_dt, self._lower, self._upper)
        for i in range(self.substeps):
            self._servo(refs[i], slope)
            if self._push_steps > 0:
                d.xfrc_applied[self._base_id, 0:3] = self._push_force
                self._push_steps -= 1
            else:
                d.xfrc_applied[self._base_id, 0:3] = 0.0
            self._physics_step()
            for j, side in enumerate(SIDES):
                add_wrench(acc, j, self._foot_wrench(side)[0])
        d.xfrc_applied[self._base_id, 0:3] = 0.0
        self._tick += 1
        self._last = self._observe(acc / self.substeps)
        return self._last

    def center_of_mass(self) -> np.ndarray:
        d = self._require_world()
        mujoco.mj_kinematics(self._model, d)
        mujoco.mj_comPos(self._model, d)
        return np.array(d.subtree_com[self._base_id])

    def render(self, width: int = 320, height: int = 240, distance: float = 2.6) -> np.ndarray:
        raise SimError("render: the MuJoCo backend has no headless renderer here (the report renders with PyBullet)")

    # ---- internals ----------------------------------------------------------------------------
    def _require_world(self) -> mujoco.MjData:
        self._require_open()
        if self._data is None or self._last is None:
            raise SimError("call reset() before step()")
        return self._data

    def _servo(self, q_ref: np.ndarray, dq_ref: np.ndarray) -> None:
        d = self._data
        assert d is not None
        if self._servo_constraint:
            self._model.eq_data[self._eq, 0] = q_ref + self._eq_lead * dq_ref
            return
        d.ctrl[self._act] = q_ref + SERVO_TIME_CONSTANT * dq_ref  # k_p (ctrl - q) - k_v q̇ = k_p (q_ref - q) + k_v (q̇_ref - q̇)

    def _physics_step(self) -> None:
        """One physics step (``MJ_SUBSTEPS`` MuJoCo steps) of the effort-bounded constraint servo
        (module docstring, "Servo"): each MuJoCo step is first taken with every joint's equality
        constraint active; if a joint's constraint force exceeded its effort, the step is rolled
        back (``mj_setState``) and re-taken with that joint's constraint off and its motor at
        +-effort in the direction of the force, until no active joint is over its bound."""
        m, d = self._model, self._data
        assert d is not None
        if not self._servo_constraint or not self._bounded:
            mujoco.mj_step(m, d, MJ_SUBSTEPS)
            if self._servo_constraint:
                self._tau = self._constraint_torque()
            return
        eff = self._effort
        for _ in range(MJ_SUBSTEPS):
            if self._saturated.any():  # every step first tries the full constraint: a joint leaves saturation
                d.eq_active[self._eq] = 1  # as soon as its demand is back inside the bound
                d.ctrl[self._act] = 0.0
                self._saturated[:] = False
            mujoco.mj_getState(m, d, self._state, _STATE_SIG)
            sat = self._saturated
            motor = np.zeros(len(JOINT_NAMES))
            while True:
                mujoco.mj_step(m, d)
                tau = self._constraint_torque()
                ratio = np.where(sat, 0.0, np.abs(tau) / eff)
                worst = int(np.argmax(ratio))
                if ratio[worst] <= 1.0:
                    break
                over = np.zeros(len(JOINT_NAMES), dtype=bool)
                over[worst] = True
                mujoco.mj_setState(m, d, self._state, _STATE_SIG)
                motor[over] = np.copysign(eff[over], tau[over])
                sat |= over
                d.eq_active[self._eq[sat]] = 0
                d.ctrl[self._act] = motor
            tau[sat] = d.actuator_force[self._act[sat]]
            self._tau = tau

    def _constraint_torque(self) -> np.ndarray:
        """The equality constraints' forces [N m] of the last step, in JOINT_NAMES order (a joint
        equality row's Jacobian is the unit vector of its dof); 0 for a deactivated one."""
        d = self._data
        assert d is not None
        tau = np.zeros(len(JOINT_NAMES))
        ne = int(d.ne)  # the equality rows come first
        j = self._eq_joint[np.asarray(d.efc_id[:ne])]
        tau[j] = d.efc_force[:ne]
        return tau

    def _servo_torque(self) -> np.ndarray:
        """The servo torques [N m] of the last step, in JOINT_NAMES order: the constraint's force,
        a saturated joint's motor torque."""
        d = self._data
        assert d is not None
        if not self._servo_constraint:
            return np.array(d.actuator_force[self._act])
        return self._tau.copy()

    def _place_on_ground(self, clearance: float) -> None:
        d = self._data
        assert d is not None
        ankles = [self._ankle_pose(side) for side in SIDES]
        mids = [a + R @ np.array([0.0, 0.0, -self.robot.ankle_height]) for a, R in ankles]
        shift = ground_shift(ankles, mids, foot_corner_points(self.robot), clearance)
        if self._free:
            d.qpos[0:3] += shift
        else:
            self._model.body_pos[self._base_id] += shift
        mujoco.mj_kinematics(self._model, d)

    def _ankle_pose(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        d = self._data
        assert d is not None
        b = self._ankle_id[side]
        return np.array(d.xpos[b]), np.array(d.xmat[b]).reshape(3, 3)

    def _base_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """base_link origin position, orientation (xyzw), linear and angular velocity, in odom."""
        d = self._data
        assert d is not None
        b = self._base_id
        pos = np.array(d.xpos[b])
        quat = np.array(d.xquat[b])
        if self._free:
            R = _rot_from_wxyz(quat)
            v = np.array(d.qvel[0:3])
            w = R @ np.array(d.qvel[3:6])
        else:
            v, w = np.zeros(3), np.zeros(3)
        return pos, _quat_wxyz_to_xyzw(quat), v, w

    def _foot_wrench(self, side: str) -> tuple[Wrench, np.ndarray, np.ndarray]:
        """(sensor wrench, contact points (K, 3) in odom, sole pose (x, y, z, pitch))."""
        m, d = self._model, self._data
        assert d is not None
        a, R = self._ankle_pose(side)
        geoms = self._foot_geoms[side]
        force = np.zeros(3)
        moment = np.zeros(3)
        pts = []
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in geoms and g2 == self._ground_geom:
                sign = -1.0  # the force of geom 1 (the foot) on geom 2: ground on foot is its opposite
            elif g2 in geoms and g1 == self._ground_geom:
                sign = 1.0
            else:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            frame = np.asarray(c.frame).reshape(3, 3)  # rows: normal, tangent 1, tangent 2
            f = sign * (frame.T @ f6[0:3])
            p = np.array(c.pos)
            force += f
            rx, ry, rz = (p - a).tolist()
            fx, fy, fz = f.tolist()
            # np.cross(p - a, f) in plain floats: its own operations (a1 b2 - a2 b1, ...), bit for
            # bit, without its per-call overhead (it was half of a MuJoCo tick's time)
            moment += np.array([ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx])
            pts.append(p)
        sole = a + R @ np.array([0.0, 0.0, -self.robot.ankle_height])
        sole_pose = np.array([sole[0], sole[1], sole[2], pitch_of(R)])
        contacts = np.array(pts) if pts else np.zeros((0, 3))
        return Wrench(force=R.T @ force, torque=R.T @ moment), contacts, sole_pose

    def _observe(self, mean_wrench: np.ndarray | None = None) -> Observation:
        d = self._data
        assert d is not None
        q = np.array(d.qpos[self._qadr])
        dq = np.array(d.qvel[self._dadr])
        tau = self._servo_torque()
        base = self._base_state()
        orn = base[1]
        R = _rot_from_wxyz(np.array([orn[3], orn[0], orn[1], orn[2]]))
        wrenches: dict[str, Wrench] = {}
        contacts: dict[str, np.ndarray] = {}
        soles: dict[str, np.ndarray] = {}
        for j, side in enumerate(SIDES):
            wrenches[side], contacts[side], soles[side] = self._foot_wrench(side)
            if mean_wrench is not None:
                wrenches[side] = wrench_of(mean_wrench, j)
        return self._observation((q, dq, tau), base, R, wrenches, contacts, soles)
