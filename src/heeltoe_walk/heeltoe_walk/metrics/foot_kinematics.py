"""Ground-truth feet by forward kinematics (Pinocchio on the generated URDF): sole frames, sole
corners, sole pitch θ (REP-103, θ > 0 lifts the heel) and trunk tilt."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from heeltoe_model.robot import RobotParams, urdf_path_for
from heeltoe_msgs_py.contract import JOINT_NAMES, SIDES
from heeltoe_walk.metrics.thresholds import MetricsError


@lru_cache(maxsize=4)
def _pin_model(urdf: str) -> Any:
    import pinocchio as pin

    return pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())


class FootKinematics:
    """Sole frames and sole corners in ``odom`` from a base pose and the 12 joint angles."""

    def __init__(self, robot: RobotParams) -> None:
        import pinocchio as pin

        self._pin = pin
        self.robot = robot
        self.model = _pin_model(str(urdf_path_for(robot)))
        self.data = self.model.createData()
        names = [self.model.names[i] for i in range(2, self.model.njoints)]
        if names != list(JOINT_NAMES):
            raise MetricsError(f"URDF joint order {names} differs from JOINT_NAMES")
        self.sole_ids = {s: self.model.getFrameId(f"{s}sole") for s in SIDES}
        half = 0.5 * robot.foot_width
        # sole corners in the sole frame: toe-left, toe-right, heel-right, heel-left
        self.corners_local = np.array(
            [
                [robot.toe_offset, half, 0.0],
                [robot.toe_offset, -half, 0.0],
                [robot.heel_offset, -half, 0.0],
                [robot.heel_offset, half, 0.0],
            ]
        )

    def soles(self, base_pos: np.ndarray, base_quat_xyzw: np.ndarray, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per side: (sole position (N, 3), sole rotation (N, 3, 3)) in odom."""
        n = len(q)
        out = {s: (np.zeros((n, 3)), np.zeros((n, 3, 3))) for s in SIDES}
        config = np.zeros(self.model.nq)
        for k in range(n):
            config[0:3] = base_pos[k]
            quat = np.asarray(base_quat_xyzw[k], dtype=float)
            norm = np.linalg.norm(quat)
            config[3:7] = quat / norm if norm > 0 else (0.0, 0.0, 0.0, 1.0)  # Pinocchio q: x y z w
            config[7:] = q[k]
            self._pin.forwardKinematics(self.model, self.data, config)
            for s, fid in self.sole_ids.items():
                m = self._pin.updateFramePlacement(self.model, self.data, fid)
                out[s][0][k] = m.translation
                out[s][1][k] = m.rotation
        return out

    def corners(self, sole_pos: np.ndarray, sole_rot: np.ndarray) -> np.ndarray:
        """Sole corners (N, 4, 3) in odom."""
        return sole_pos[:, None, :] + np.einsum("nij,kj->nki", sole_rot, self.corners_local)


def sole_pitch(rot: np.ndarray) -> np.ndarray:
    """Pitch about +y of rotations (N, 3, 3) [rad], ZYX convention: θ = atan2(-R_zx, hypot(R_xx, R_yx))."""
    return np.arctan2(-rot[:, 2, 0], np.hypot(rot[:, 0, 0], rot[:, 1, 0]))


def trunk_tilt(quat_xyzw: np.ndarray) -> np.ndarray:
    """Angle between the trunk's z axis and the vertical [rad]: acos(R_zz), R_zz = 1 - 2(x² + y²)."""
    q = np.asarray(quat_xyzw, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    rzz = 1.0 - 2.0 * (q[:, 0] ** 2 + q[:, 1] ** 2)
    return np.arccos(np.clip(rzz, -1.0, 1.0))


# ---------------------------------------------------------------------------------------
