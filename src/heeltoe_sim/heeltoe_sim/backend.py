"""The PyBullet world of heeltoe: ground, robot, joint servos, ankle force-torque sensors, IMU.

The backend seam (``reset() / step(command) -> Observation / close()``, see
:mod:`heeltoe_msgs_py.types`) so that the controller core runs against this world or an ideal
model with the same code.  No rclpy here: :mod:`heeltoe_sim.node` is the ROS adapter.

World
-----
* ``odom`` is the PyBullet world: x forward, y left, z up (REP-103), origin on the ground at the
  midpoint between the feet at the start (the stand pose puts both soles on z = 0 under the hips,
  so that midpoint is the world origin).
* Ground: pybullet_data's ``plane.urdf`` (a static box whose top face is z = 0, with a checker
  texture for :meth:`PyBulletBackend.render`), lateral friction 1, rolling and spinning friction
  0, restitution 0.  Bullet combines friction coefficients as ``μ = μ_ground μ_foot`` (and
  rolling/spinning as ``ρ_foot μ_ground + ρ_ground μ_foot``), so the contact coefficients are
  the feet's, from ``robot.yaml`` (``foot_lateral_friction``, ``foot_rolling_friction``,
  ``foot_spinning_friction``).
* Foot contact: Bullet's soft contact on the foot links, ``CONTACT_STIFFNESS`` [N/m] and
  ``CONTACT_DAMPING`` [N s/m] per contact point (Bullet turns them into a per-point ERP/CFM),
  restitution 0, friction anchors on (the contact points stick while they exist, so a standing
  foot does not creep).  With the 4 corner points of a flat foot this is 4e6 N/m per foot: the
  robot sinks ~0.1 mm standing, the contact is over-damped (no bounce), and the load splits
  between the feet as the compliance says instead of as the order of the constraint solver says
  (a rigid contact splits a symmetric stance 49/51 %).
* No link velocity damping (PyBullet's default 0.04 is set to 0); joint viscous damping is the
  URDF's ``joint_damping`` from ``robot.yaml`` (Bullet applies ``τ_d = -d q̇``).
* Standing in the stand pose the ZMP is NOT the midpoint between the feet: the bent legs put
  the thigh and shank masses ahead of the hip-ankle line, so the whole-body COM, and with it
  the static ZMP, lies ``x = (m_thigh + m_shank) l_t sin(-q_hip) / M`` ≈ 31 mm ahead of the
  ankles at h = 0.55 m (tested against this closed form).

Joint servo (the control law)
-----------------------------
Each joint is driven by Bullet's velocity-level motor constraint (``POSITION_CONTROL``), solved
implicitly together with the contacts, with the URDF effort limit as the maximum torque.  Per
physics step of length Δt it applies the torque ``|τ| <= τ_max`` that makes the joint velocity at
the end of the step

    q̇⁺ = q̇ + k_p (q_ref - q) / Δt + k_v (q̇_ref - q̇)  =  q̇_ref + (q_ref - q) / T_servo   (k_v = 1)

with ``k_p = positionGain = Δt / T_servo`` and ``k_v = velocityGain = 1`` (Bullet's
``btMultiBodyJointMotor`` constraint row: ``rhs = k_p (q_ref - q)/Δt + q̇ + k_v (q̇_ref - q̇)``,
impulse bounded by ``τ_max Δt``).  Unsaturated
and with ``q̇_ref = 0`` the position error decays by ``(1 - k_p)`` per step, i.e. with the time
constant ``T_servo = SERVO_TIME_CONSTANT`` (10 ms) whatever ``physics_rate_hz`` is; the
equivalent stiffness is ``I_eff k_p / Δt²`` (≈ 2e6 N m/rad for the stance ankle), i.e. the joints
are position-stiff up to their effort limit -- the walk is position-controlled.  (Gains above
k_p ≈ 0.3 at 1 kHz make the constraint solver chatter; 0.1 does not.)

A command ``(q*, q̇*)`` answering the observation at ``t_k`` is the state the joints should
reach at the END of the control period, ``t_k+1 = t_k + T`` (the controller computes it from the
plan's sample k+1).  Over the period the servo reference runs along the feed-forward velocity
INTO that point, ``q_ref(t) = q* - q̇* (t_k+1 - t)``, evaluated at the start of each physics step
(``StepOptions.command_at_end``).  Reading the command as the reference at ``t_k`` instead (extrapolated
to ``q* + q̇* T``) made every joint lead the plan by one tick: 5.9 mrad RMS / 55 mrad max joint
error and feet rotations 3 deg ahead in double support, against 0.5 / 7 mrad now (table 7.1,
4 steps, measured with ``tools/closed_loop.py``).  Targets are clipped into
the URDF position limits; the URDF velocity limits are not enforced (Bullet's array motor
interface has no velocity cap) -- the planner's joint velocities must respect them.  Applied
torques (the motor's, without the damping torque) are reported as ``Observation.tau``.

Force-torque sensors
--------------------
An **ideal six-axis sensor under a massless foot**: the wrench the GROUND exerts on the foot
(the convention of :class:`heeltoe_msgs_py.types.Wrench`), expressed in the ankle frame
(``l_ankle`` / ``r_ankle``, the ``<s>ankle`` link frame, origin at the ankle point) and taken
about the ankle point ``a``.  From the K contact points ``c_i`` of the foot with the ground
(``p.getContactPoints``: position on the ground ``c_i``, normal ``n_i`` from the ground to the
foot, normal force ``N_i``, friction forces ``φ1_i, φ2_i`` along ``d1_i, d2_i``):

    f_i = N_i n_i - φ1_i d1_i - φ2_i d2_i          (ground on foot, world axes)
    F = R_aᵀ Σ f_i ,    τ = R_aᵀ Σ (c_i - a) × f_i

PyBullet reports the friction terms as the force on the *ground* (verified: a constant push
``P`` on the standing robot is balanced by ``Σ f_i = -P``, see the tests), hence the minus
signs.  Standing, ``F_z`` of the two sensors sums to ``M g``.  A real sensor between the shank
and the foot would read this minus the foot's weight and inertia (3 kg per foot here); the
ideal sensor is what eq. (6.1)-(6.2) assume.  With it, for a flat foot with the ankle on the
sole (``ankle_height = 0``), the ZMP of one foot is ``p = a + R_a (-τ_y / F_z, τ_x / F_z, 0)``
(moments about p vanish: ``τ_p = τ_a + (a - p) × F = 0`` in x and y).  The thesis' eq. (6.1)
writes ``+τ_y / F_z``: its sensor reports the foot's wrench on the ground (the opposite sign)
in its mirrored (y right) axes.

The reading is the MEAN of the wrench over the physics steps of the control period
(``StepOptions.wrench_average``): a real sensor's ADC filters before it samples, and a point sample of
PyBullet's contact solution at a 1 kHz step aliases the heel/toe edge contact chatter into the
200 Hz stream (measured, 12 steps of table 7.1 in closed loop: lateral ZMP error 27 -> 22 mm RMS).

IMU (at base_link)
------------------
Orientation of ``base_link`` in odom; angular velocity in ``base_link``; linear acceleration in
``base_link`` as a real accelerometer reports it, the specific force

    a_imu = R_bᵀ (a_b - g_vec),  g_vec = (0, 0, -g),  a_b = (v_b(t_k) - v_b(t_{k-1})) / T

(``+g`` along z at rest), with ``v_b`` the velocity of the base_link origin and ``T`` the control
period (backward finite difference; 0 + g at the first observation after a reset).

Determinism
-----------
``reset()`` rebuilds the world from scratch (``resetSimulation``), the broadphase pair order is
deterministic (``deterministicOverlappingPairs``), and nothing is random: two backends given
the same commands produce bit-identical observations, also in one process (each backend has
its own physics client; every call passes its ``physicsClientId``).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet as p
import pybullet_data

from heeltoe_model.robot import GRAVITY
from heeltoe_msgs_py.contract import JOINT_NAMES, SIDES
from heeltoe_msgs_py.types import JointCommand, Observation, Wrench
from heeltoe_sim.backend_base import (  # noqa: F401 (check_rates, CONTACT_*, SERVO_*: re-exported)
    CONTACT_DAMPING,
    CONTACT_STIFFNESS,
    FIXED_BASE_CLEARANCE,
    SERVO_TIME_CONSTANT,
    BackendBase,
    SimError,
    add_wrench,
    check_rates,
    foot_corner_points,
    ground_shift,
    servo_references,
    wrench_of,
)
from heeltoe_sim.bullet_sensors import add_feet_wrenches, contact_wrench, sole_pose_of
from heeltoe_sim.bullet_sensors import rot as _rot

log = logging.getLogger(__name__)

VELOCITY_GAIN = 1.0  # k_v [-]: Bullet velocityGain (full velocity feed-forward)
SOLVER_ITERATIONS = 50  # Bullet's default, stated so that it cannot change under us
GROUND_URDF = "plane.urdf"


@dataclass(frozen=True)
class StepOptions:
    """How :meth:`PyBulletBackend.step` reads a command and the F/T sensors (the product's defaults;
    the others are the variants that were measured and not adopted, kept as options for experiments,
    ``tools/closed_loop.py --sim FIELD=VALUE``).

    continuous_reference: the servo reference continuous across ticks (see "Joint servo");
    command_at_end: a command is the reference at the END of its control period (see "Joint servo");
    wrench_average: the F/T reading averaged over the control period (see "Force-torque sensors");
    fast_step: the per-physics-step F/T sums by ``_feet_fast`` (bit-identical to ``_foot_wrench``, faster).
    """

    continuous_reference: bool = False
    command_at_end: bool = True
    wrench_average: bool = True
    fast_step: bool = True


class PyBulletBackend(BackendBase):
    """PyBullet simulation of the heeltoe biped (see the module docstring for the models).

    ``physics_rate_hz / control_rate_hz`` must be an integer ``n``: one :meth:`step` is ``n``
    physics steps of ``Δt = 1 / physics_rate_hz`` [s].  ``seed`` is kept for sensor noise; the
    world itself has no randomness.  ``fixed_base`` bolts ``base_link`` to the world with the
    feet ``FIXED_BASE_CLEARANCE`` above the ground (joint-tracking tests with the legs in the air).
    """

    def __init__(self, *args: Any, step_options: StepOptions | None = None, **kwargs: Any) -> None:
        """:class:`BackendBase`'s arguments, and how a step reads commands and sensors (``step_options``)."""
        self.step_options = StepOptions() if step_options is None else step_options
        super().__init__(*args, **kwargs)

    def _open(self, gui: bool) -> None:
        """Connect to a PyBullet physics server (the GUI or DIRECT); the servo gains."""
        self._gui = gui
        self._cid = p.connect(p.GUI if gui else p.DIRECT)
        if self._cid < 0:
            raise SimError("cannot connect to a PyBullet physics server")
        self._closed = False
        self._effort = [self.robot.limit(n).effort for n in JOINT_NAMES]
        self._kp = [self.physics_dt / SERVO_TIME_CONSTANT] * len(JOINT_NAMES)
        self._kv = [VELOCITY_GAIN] * len(JOINT_NAMES)

    # ---- life cycle ---------------------------------------------------------------------------
    @property
    def client_id(self) -> int:
        return self._cid

    def reset(self, q: Sequence[float] | np.ndarray | None = None) -> Observation:
        """Rebuild the world with the robot in joint pose ``q`` (default: the stand pose), settled.

        The robot is placed upright with the lowest point of its feet on z = 0 and the midpoint
        of the two sole frames at the world origin, its joints held at ``q`` by the servos;
        gravity is ramped up over ``SETTLE_RAMP`` and held for ``SETTLE_HOLD`` (so the contacts
        are loaded without an impact).  Then the clock is set to t = 0 and ``q`` becomes the
        held command.  Returns the observation at t = 0.
        """
        self._require_open()
        q0 = self._reset_q(q)
        cid = self._cid
        p.resetSimulation(physicsClientId=cid)
        p.setPhysicsEngineParameter(
            fixedTimeStep=self.physics_dt,
            numSubSteps=0,
            numSolverIterations=SOLVER_ITERATIONS,
            deterministicOverlappingPairs=1,
            physicsClientId=cid,
        )
        p.setTimeStep(self.physics_dt, physicsClientId=cid)
        p.setGravity(0.0, 0.0, 0.0, physicsClientId=cid)
        self._ground = p.loadURDF(
            str(pybullet_data.getDataPath() + "/" + GROUND_URDF), useFixedBase=True, physicsClientId=cid
        )
        p.changeDynamics(
            self._ground, -1, lateralFriction=1.0, rollingFriction=0.0, spinningFriction=0.0,
            restitution=0.0, physicsClientId=cid,
        )
        self._body = p.loadURDF(
            self._urdf,
            [0.0, 0.0, self.robot.stand_trunk_height()],
            [0.0, 0.0, 0.0, 1.0],
            useFixedBase=False,
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=cid,
        )
        self._index_links()
        for link in range(-1, p.getNumJoints(self._body, physicsClientId=cid)):
            p.changeDynamics(self._body, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        for side in SIDES:
            p.changeDynamics(
                self._body, self._ankle_link[side],
                lateralFriction=self.robot.foot_lateral_friction,
                rollingFriction=self.robot.foot_rolling_friction,
                spinningFriction=self.robot.foot_spinning_friction,
                restitution=0.0,
                contactStiffness=self.contact_stiffness,
                contactDamping=self.contact_damping,
                frictionAnchor=1,
                physicsClientId=cid,
            )
        self._color_links()
        for j, qj in zip(self._joints, q0):
            p.resetJointState(self._body, j, float(qj), 0.0, physicsClientId=cid)
        self._place_on_ground(FIXED_BASE_CLEARANCE if self.fixed_base else 0.0)
        if self.fixed_base:
            pos, orn = p.getBasePositionAndOrientation(self._body, physicsClientId=cid)
            p.createConstraint(
                self._body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pos, childFrameOrientation=orn,
                physicsClientId=cid,
            )
        n_ramp, n_hold = self._reset_hold(q0)
        self._ref_end = q0.copy()
        self._apply_targets(self._hold.position, self._hold.velocity)
        for i in range(1, n_ramp + n_hold + 1):
            if i <= n_ramp:
                p.setGravity(0.0, 0.0, -GRAVITY * i / n_ramp, physicsClientId=cid)
            p.stepSimulation(physicsClientId=cid)
        return self._settled()

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if not self._closed:
            self._closed = True
            try:
                p.disconnect(physicsClientId=self._cid)
            except p.error:  # already gone
                pass

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass

    # ---- stepping -----------------------------------------------------------------------------
    def step(self, command: JointCommand | None = None) -> Observation:
        """Apply ``command`` (``None``: hold the last valid one) and advance one control period."""
        self._require_world()
        if command is not None:
            self._hold = self.validate_command(command)
        T = self.control_period
        q_cmd, dq_ref = self._hold.position, self._hold.velocity
        opt = self.step_options
        if opt.continuous_reference:
            start = self._ref_end
            end = q_cmd + dq_ref * T
            slope = (end - start) / T
        elif opt.command_at_end:
            start, end, slope = q_cmd - dq_ref * T, q_cmd, dq_ref
        else:
            start, end, slope = q_cmd, q_cmd + dq_ref * T, dq_ref
        moving = bool(np.any(slope != 0.0))
        cid = self._cid
        acc = np.zeros(12) if opt.wrench_average else None
        fast = opt.fast_step and acc is not None
        acc_f = [0.0] * 12
        last_feet = None
        n = self.substeps
        if fast:  # every physics step's servo reference at once (the same products and sums)
            refs = servo_references(start, slope, n if moving else 1, self.physics_dt, self._lower, self._upper)
        for i in range(n):
            if i == 0 or moving:
                q_ref = refs[i] if fast else np.clip(start + slope * (i * self.physics_dt), self._lower, self._upper)
                self._apply_targets(q_ref, slope)
            if self._push_steps > 0:
                com = p.getBasePositionAndOrientation(self._body, physicsClientId=cid)[0]
                p.applyExternalForce(self._body, -1, self._push_force.tolist(), com, p.WORLD_FRAME, physicsClientId=cid)
                self._push_steps -= 1
            p.stepSimulation(physicsClientId=cid)
            if acc is not None:
                if fast:  # the last step's contacts and sole poses are the observation's (same state)
                    last_feet = self._feet_fast(acc_f, full=i == n - 1)
                else:
                    for j, side in enumerate(SIDES):
                        add_wrench(acc, j, self._foot_wrench(side)[0])
        if fast:
            acc = np.array(acc_f)
        self._ref_end = end
        self._tick += 1
        self._last = self._observe(None if acc is None else acc / self.substeps, last_feet)
        return self._last

    # ---- ground truth helpers ---------------------------------------------------------------
    def center_of_mass(self) -> np.ndarray:
        """Whole-body centre of mass in odom [m] (Σ m_i c_i / Σ m_i over all links)."""
        self._require_world()
        cid = self._cid
        total = 0.0
        acc = np.zeros(3)
        base_com = p.getBasePositionAndOrientation(self._body, physicsClientId=cid)[0]
        m = self._masses[-1]
        acc += m * np.asarray(base_com)
        total += m
        states = p.getLinkStates(self._body, self._all_links, computeForwardKinematics=1, physicsClientId=cid)
        for link, st in zip(self._all_links, states):
            m = self._masses[link]
            if m > 0.0:
                acc += m * np.asarray(st[0])
                total += m
        return acc / total

    def render(self, width: int = 320, height: int = 240, distance: float = 2.6) -> np.ndarray:
        """An RGB image (H, W, 3) uint8 from a camera following the trunk from the robot's
        right side (looking along +y, x to the right), tiny software renderer (headless)."""
        from heeltoe_sim.camera import side_view_matrices

        self._require_world()
        target = p.getBasePositionAndOrientation(self._body, physicsClientId=self._cid)[0]
        view, proj = side_view_matrices(target, width, height, distance)
        _, _, rgba, _, _ = p.getCameraImage(
            int(width), int(height), view, proj, renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self._cid,
        )
        img = np.asarray(rgba, dtype=np.uint8).reshape(int(height), int(width), 4)
        return np.ascontiguousarray(img[:, :, :3])

    # ---- internals ----------------------------------------------------------------------------
    def _require_world(self) -> None:
        self._require_open()
        if self._last is None:
            raise SimError("call reset() before step()")

    def _index_links(self) -> None:
        cid, body = self._cid, self._body
        by_joint: dict[str, int] = {}
        by_link: dict[str, int] = {}
        n = p.getNumJoints(body, physicsClientId=cid)
        for j in range(n):
            info = p.getJointInfo(body, j, physicsClientId=cid)
            by_joint[info[1].decode()] = j
            by_link[info[12].decode()] = j
        missing = [name for name in JOINT_NAMES if name not in by_joint]
        if missing:
            raise SimError(f"URDF {self._urdf} lacks joints {missing}")
        self._joints = [by_joint[name] for name in JOINT_NAMES]
        self._ankle_link = {s: by_link[f"{s}ankle"] for s in SIDES}
        self._sole_link = {s: by_link[f"{s}sole"] for s in SIDES}
        self._all_links = list(range(n))
        self._masses = {link: p.getDynamicsInfo(body, link, physicsClientId=cid)[0] for link in range(-1, n)}
        info = p.getDynamicsInfo(body, -1, physicsClientId=cid)
        # base_link frame relative to the base inertial frame (what PyBullet reports as the base pose)
        self._base_from_com = p.invertTransform(info[3], info[4])
        self._foot_corners = foot_corner_points(self.robot)
        self._fast_links = [self._ankle_link[s] for s in SIDES]
        self._fast_links_full = [link for s in SIDES for link in (self._ankle_link[s], self._sole_link[s])]

    def _color_links(self) -> None:
        """Trunk grey-blue, left leg red, right leg green (for the rendered GIF)."""
        cid, body = self._cid, self._body
        p.changeVisualShape(body, -1, rgbaColor=[0.55, 0.6, 0.7, 1.0], physicsClientId=cid)
        colors = {"l_": [0.85, 0.35, 0.3, 1.0], "r_": [0.3, 0.7, 0.4, 1.0]}
        for j in range(p.getNumJoints(body, physicsClientId=cid)):
            name = p.getJointInfo(body, j, physicsClientId=cid)[12].decode()
            for side, rgba in colors.items():
                if name.startswith(side):
                    p.changeVisualShape(body, j, rgbaColor=rgba, physicsClientId=cid)

    def _place_on_ground(self, clearance: float = 0.0) -> None:
        """Shift the base so the lowest foot corner is at z = ``clearance`` [m] (0: on the
        ground) and the soles' midpoint at x = y = 0."""
        cid, body = self._cid, self._body
        ankles, mids = [], []
        for side in SIDES:
            st = p.getLinkState(body, self._ankle_link[side], computeForwardKinematics=1, physicsClientId=cid)
            ankles.append((np.asarray(st[4]), _rot(st[5])))
            sole = p.getLinkState(body, self._sole_link[side], computeForwardKinematics=1, physicsClientId=cid)
            mids.append(np.asarray(sole[4]))
        base_pos, base_orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
        shift = ground_shift(ankles, mids, self._foot_corners, clearance)
        p.resetBasePositionAndOrientation(body, (np.asarray(base_pos) + shift).tolist(), base_orn, physicsClientId=cid)

    def _apply_targets(self, q_ref: np.ndarray, dq_ref: np.ndarray) -> None:
        p.setJointMotorControlArray(
            self._body,
            self._joints,
            p.POSITION_CONTROL,
            targetPositions=q_ref.tolist(),
            targetVelocities=dq_ref.tolist(),
            forces=self._effort,
            positionGains=self._kp,
            velocityGains=self._kv,
            physicsClientId=self._cid,
        )

    def _base_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """base_link origin position, orientation (xyzw), linear and angular velocity, in odom."""
        cid, body = self._cid, self._body
        com_pos, com_orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
        pos, orn = p.multiplyTransforms(com_pos, com_orn, self._base_from_com[0], self._base_from_com[1])
        v_com, w = p.getBaseVelocity(body, physicsClientId=cid)
        pos_a, w_a = np.asarray(pos), np.asarray(w)
        # v = v_com + ω × r in plain floats: np.cross's own operations (a1 b2 - a2 b1, ...), ~40 µs less
        rx, ry, rz = pos[0] - com_pos[0], pos[1] - com_pos[1], pos[2] - com_pos[2]
        wx, wy, wz = w
        v = np.asarray(v_com) + np.array([wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx])
        return pos_a, np.asarray(orn), v, w_a

    def _foot_wrench(self, side: str) -> tuple[Wrench, np.ndarray, np.ndarray]:
        """(sensor wrench, contact points (K, 3) in odom, sole pose (x, y, z, pitch))."""
        cid, body = self._cid, self._body
        ankle, sole = p.getLinkStates(
            body, [self._ankle_link[side], self._sole_link[side]], computeForwardKinematics=1, physicsClientId=cid
        )
        a = np.asarray(ankle[4])
        R = _rot(ankle[5])
        contacts = p.getContactPoints(body, self._ground, self._ankle_link[side], -1, physicsClientId=cid)
        pts, force, moment = contact_wrench(contacts, a)
        sole_pose = sole_pose_of(sole)
        return Wrench(force=R.T @ force, torque=R.T @ moment), pts, sole_pose

    def _feet_fast(self, acc: list[float], full: bool) -> list[tuple[np.ndarray, np.ndarray]] | None:
        """Add both feet's sensor wrenches (l: force, torque, r: force, torque) to ``acc`` [12],
        exactly as :meth:`_foot_wrench` computes them (the same floating-point operations in
        the same order, tested bit for bit), with one ``getLinkStates`` and one
        ``getContactPoints`` call for both feet and plain-float arithmetic instead of small
        numpy arrays (``StepOptions.fast_step``).  With ``full``, also returns per foot what
        :meth:`_observe` needs: (contact points (K, 3), sole pose) -- the observation's
        own, taken in the same state."""
        cid, body = self._cid, self._body
        links = self._fast_links_full if full else self._fast_links
        states = p.getLinkStates(body, links, computeForwardKinematics=1, physicsClientId=cid)
        contacts = p.getContactPoints(body, self._ground, physicsClientId=cid)
        return add_feet_wrenches(acc, states, contacts, self._ankle_link, full)

    def _observe(
        self,
        mean_wrench: np.ndarray | None = None,
        feet: list[tuple[np.ndarray, np.ndarray]] | None = None,
    ) -> Observation:
        cid = self._cid
        states = p.getJointStates(self._body, self._joints, physicsClientId=cid)
        q = np.array([s[0] for s in states])
        dq = np.array([s[1] for s in states])
        tau = np.array([s[3] for s in states])
        base = self._base_state()
        R = _rot(base[1])
        wrenches: dict[str, Wrench] = {}
        contacts: dict[str, np.ndarray] = {}
        soles: dict[str, np.ndarray] = {}
        for j, side in enumerate(SIDES):
            if feet is not None and mean_wrench is not None:  # from step()'s last physics step, this same state
                contacts[side], soles[side] = feet[j][0], feet[j][1]
            else:
                wrenches[side], contacts[side], soles[side] = self._foot_wrench(side)
            if mean_wrench is not None:
                wrenches[side] = wrench_of(mean_wrench, j)
        return self._observation((q, dq, tau), base, R, wrenches, contacts, soles)
