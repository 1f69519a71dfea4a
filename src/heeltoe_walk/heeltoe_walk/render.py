"""Kinematic replay of a recorded walk as an animated GIF (PyBullet, headless).

A private PyBullet ``DIRECT`` instance (its own client id, no physics stepping) loads the robot's
URDF (:func:`heeltoe_model.robot.urdf_path_for`) and a ground plane; for every frame time (sim
time, ``1/fps`` apart) the base pose is set from ``/heeltoe_sim/odom`` and the 12 joints from
``/joint_states`` (nearest sample), the planned footprints (``/heeltoe_planner/footsteps``) are
drawn as flat plates, and ``getCameraImage(ER_TINY_RENDERER)`` renders the view of a camera that
follows the trunk from the side-front.  The frames are written with Pillow (adaptive palette,
``loop=0``).
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from heeltoe_model.robot import RobotParams, load_robot, urdf_path_for
from heeltoe_msgs_py.contract import JOINT_NAMES, TOPIC_JOINT_STATES, TOPIC_ODOM, TOPIC_PLAN_FOOTSTEPS
from heeltoe_walk.metrics import WalkData, load_walk_data

_log = logging.getLogger(__name__)

RENDER_TOPICS = (TOPIC_ODOM.name, TOPIC_JOINT_STATES.name, TOPIC_PLAN_FOOTSTEPS.name)
_COLORS = {
    "base": (0.35, 0.45, 0.60, 1.0),
    "l_": (0.85, 0.35, 0.25, 1.0),
    "r_": (0.25, 0.45, 0.85, 1.0),
}


class RenderError(ValueError):
    """The replay cannot be rendered (no odometry / joint states, bad size or rate)."""


def _load(source: Any) -> WalkData:
    if isinstance(source, WalkData):
        return source
    if isinstance(source, (str, os.PathLike)):
        from heeltoe_walk import bag

        return load_walk_data(bag.read_bag_any(source, topics=RENDER_TOPICS))
    if isinstance(source, Mapping):
        return load_walk_data(source)
    raise RenderError(f"cannot render from {type(source).__name__}; give a bag path, a decoded bag or WalkData")


def _nearest(t_src: np.ndarray, t: float) -> int:
    i = int(np.searchsorted(t_src, t))
    if i <= 0:
        return 0
    if i >= len(t_src):
        return len(t_src) - 1
    return i if abs(t_src[i] - t) < abs(t - t_src[i - 1]) else i - 1


def render_frames(
    source: Any,
    fps: float = 10.0,
    width: int = 320,
    height: int = 240,
    robot: RobotParams | None = None,
    footprints: bool = True,
    distance: float = 2.2,
    yaw_deg: float = 35.0,
    pitch_deg: float = -15.0,
    max_frames: int | None = None,
) -> list[np.ndarray]:
    """RGB frames (height, width, 3) uint8 of the replay."""
    import pybullet as pb
    import pybullet_data

    if not (8 <= width <= 4096 and 8 <= height <= 4096):
        raise RenderError(f"image size {width}x{height} must lie in [8, 4096] per side")
    if not (0.1 <= fps <= 100.0):
        raise RenderError(f"fps = {fps} must lie in [0.1, 100]")
    d = _load(source)
    if d.odom_t.size == 0 or d.js_t.size == 0:
        raise RenderError(f"the bag needs {TOPIC_ODOM.name} and {TOPIC_JOINT_STATES.name} messages to render")
    robot = robot or load_robot()
    cid = pb.connect(pb.DIRECT)
    try:
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        pb.loadURDF("plane.urdf", physicsClientId=cid)
        body = pb.loadURDF(str(urdf_path_for(robot)), [0, 0, 1], useFixedBase=False, physicsClientId=cid)
        index = {}
        for j in range(pb.getNumJoints(body, physicsClientId=cid)):
            info = pb.getJointInfo(body, j, physicsClientId=cid)
            index[info[1].decode()] = j
            link = info[12].decode()
            color = _COLORS["l_"] if link.startswith("l_") else _COLORS["r_"] if link.startswith("r_") else _COLORS["base"]
            pb.changeVisualShape(body, j, rgbaColor=color, physicsClientId=cid)
        pb.changeVisualShape(body, -1, rgbaColor=_COLORS["base"], physicsClientId=cid)
        joints = [index[n] for n in JOINT_NAMES]
        if footprints:
            for fp in d.plan_footprints:
                pts = np.asarray(fp, dtype=float)
                if pts.ndim != 2 or len(pts) < 3:
                    continue
                lo, hi = pts.min(axis=0), pts.max(axis=0)
                centre = 0.5 * (lo + hi)
                half = [max(0.5 * (hi[0] - lo[0]), 0.005), max(0.5 * (hi[1] - lo[1]), 0.005), 0.001]
                shape = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=(0.95, 0.75, 0.2, 1.0), physicsClientId=cid)
                pb.createMultiBody(0, -1, shape, [centre[0], centre[1], 0.001], physicsClientId=cid)
        proj = pb.computeProjectionMatrixFOV(fov=45.0, aspect=width / height, nearVal=0.05, farVal=20.0, physicsClientId=cid)
        t_first, t_last = float(d.odom_t[0]), float(d.odom_t[-1])
        times = np.arange(t_first, t_last + 1e-9, 1.0 / fps)
        if max_frames is not None and len(times) > max_frames:
            times = np.linspace(t_first, t_last, max_frames)
        frames = []
        for t in times:
            io, ij = _nearest(d.odom_t, t), _nearest(d.js_t, t)
            pos, quat = d.base_pos[io], d.base_quat[io]
            if not np.all(np.isfinite(pos)) or not np.all(np.isfinite(quat)) or np.linalg.norm(quat) == 0:
                continue
            pb.resetBasePositionAndOrientation(body, pos.tolist(), (quat / np.linalg.norm(quat)).tolist(), physicsClientId=cid)
            for k, j in enumerate(joints):
                angle = float(d.q[ij, k])
                if math.isfinite(angle):
                    pb.resetJointState(body, j, angle, physicsClientId=cid)
            target = [float(pos[0]), float(pos[1]), max(0.2, 0.7 * float(pos[2]))]
            view = pb.computeViewMatrixFromYawPitchRoll(target, distance, yaw_deg, pitch_deg, 0.0, 2, physicsClientId=cid)
            _, _, rgba, _, _ = pb.getCameraImage(
                width, height, view, proj, renderer=pb.ER_TINY_RENDERER, physicsClientId=cid
            )
            frames.append(np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy())
        return frames
    finally:
        pb.disconnect(physicsClientId=cid)


def write_gif(frames: Sequence[np.ndarray], out_path: str | os.PathLike[str], fps: float = 10.0) -> Path:
    """Animated GIF of RGB frames (Pillow, adaptive 256-colour palette, looping)."""
    from PIL import Image

    if not frames:
        raise RenderError("no frames to write")
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=256) for f in frames]
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(round(1000.0 / fps)), loop=0, optimize=False)
    return out


def render_gif(
    source: Any,
    out_path: str | os.PathLike[str],
    fps: float = 10.0,
    width: int = 320,
    height: int = 240,
    **kwargs: Any,
) -> dict[str, Any]:
    """Render the replay of ``source`` (bag path, decoded bag or :class:`WalkData`) to ``out_path``.

    Returns ``{"path", "frames", "render_s", "write_s", "ms_per_frame"}``.  ``kwargs`` go to
    :func:`render_frames` (``robot``, ``footprints``, ``distance``, ``yaw_deg``, ``pitch_deg``,
    ``max_frames``).
    """
    t_start = time.perf_counter()
    frames = render_frames(source, fps=fps, width=width, height=height, **kwargs)
    t_render = time.perf_counter()
    path = write_gif(frames, out_path, fps)
    t_write = time.perf_counter()
    info = {
        "path": str(path),
        "frames": len(frames),
        "render_s": t_render - t_start,
        "write_s": t_write - t_render,
        "ms_per_frame": 1e3 * (t_render - t_start) / max(1, len(frames)),
    }
    _log.info("rendered %d frames to %s in %.2f s", len(frames), path, t_write - t_start)
    return info
