"""A side camera that follows the trunk, and writing rendered frames as a GIF (no rclpy).

The camera looks along +y from the robot's right side (``eye = target - (0, d, 0)``, up = +z),
so the walking direction +x points to the right of the image and the sagittal plane -- where
heel strike, roll-over and toe-off happen -- is seen face on.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pybullet as p

FOV_DEG = 45.0  # vertical field of view [deg]
NEAR, FAR = 0.05, 20.0  # clip planes [m]
TARGET_HEIGHT = 0.45  # [m] the camera aims at this height, not at the trunk's (keeps feet in view)


def side_view_matrices(
    target_xyz: Sequence[float], width: int, height: int, distance: float = 2.6
) -> tuple[list[float], list[float]]:
    """(view, projection) matrices (OpenGL, column-major, as PyBullet wants them).

    Follows ``target_xyz`` in x only (the aim point is ``(x, y_target, TARGET_HEIGHT)``), so a
    bobbing trunk does not shake the image."""
    if width <= 0 or height <= 0:
        raise ValueError(f"image size {width} x {height} must be positive")
    x, y, _ = (float(v) for v in target_xyz)
    target = [x, y, TARGET_HEIGHT]
    eye = [x, y - float(distance), TARGET_HEIGHT + 0.15]
    view = p.computeViewMatrix(eye, target, [0.0, 0.0, 1.0])
    proj = p.computeProjectionMatrixFOV(FOV_DEG, float(width) / float(height), NEAR, FAR)
    return list(view), list(proj)


def write_gif(frames: Iterable[np.ndarray], path: str | os.PathLike[str], fps: float = 20.0) -> Path:
    """Write (H, W, 3) uint8 frames to an animated GIF at ``fps`` frames per second (looping)."""
    from PIL import Image

    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    if not images:
        raise ValueError("no frames to write")
    if not (np.isfinite(fps) and fps > 0.0):
        raise ValueError(f"fps = {fps} must be a finite number > 0")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(
        out, save_all=True, append_images=images[1:], duration=max(10, int(round(1000.0 / fps))), loop=0,
        optimize=False,
    )
    return out
