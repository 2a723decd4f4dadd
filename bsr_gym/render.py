"""Headless frames from PyBullet's CPU renderer (TinyRenderer), and video files via imageio.

Works without a display: ``getCameraImage`` with ``ER_TINY_RENDERER`` in a DIRECT client.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from bsr_gym.engines import pybullet as p

RENDER_FPS = 30
WIDTH, HEIGHT = 320, 240


class Camera:
    """A camera that follows a target point from a fixed direction."""

    def __init__(self, client: int, distance: float = 2.5, yaw: float = 40.0, pitch: float = -20.0,
                 width: int = WIDTH, height: int = HEIGHT) -> None:
        self.client, self.distance, self.yaw, self.pitch = client, distance, yaw, pitch
        self.width, self.height = width, height
        self.projection = p.computeProjectionMatrixFOV(fov=50, aspect=width / height, nearVal=0.05, farVal=50)

    def frame(self, target: Sequence[float]) -> np.ndarray:
        """(height, width, 3) uint8 image looking at ``target``."""
        view = p.computeViewMatrixFromYawPitchRoll(cameraTargetPosition=list(target), distance=self.distance,
                                                   yaw=self.yaw, pitch=self.pitch, roll=0, upAxisIndex=2)
        _, _, rgba, _, _ = p.getCameraImage(self.width, self.height, view, self.projection,
                                            renderer=p.ER_TINY_RENDERER, physicsClientId=self.client)
        return np.reshape(np.asarray(rgba, np.uint8), (self.height, self.width, 4))[:, :, :3].copy()


def capsule_between(client: int, radius: float, length: float, color: Sequence[float]) -> int:
    """A visual-only capsule body (no mass, no collision) to be placed with :func:`place_between`."""
    shape = p.createVisualShape(p.GEOM_CAPSULE, radius=radius, length=length, rgbaColor=list(color), physicsClientId=client)
    return p.createMultiBody(0.0, -1, shape, physicsClientId=client)


def steps_per_frame(time_step: float, fps: int = RENDER_FPS) -> int:
    return max(1, round(1.0 / (fps * time_step)))


def write_video(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: int = RENDER_FPS) -> Path:
    """Write frames as a GIF or MP4 (by suffix) through imageio (the `viz` extra)."""
    import imageio.v3 as iio

    path = Path(path)
    if path.suffix.lower() not in (".gif", ".mp4"):
        raise ValueError(f"video path must end in .gif or .mp4, got {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        iio.imwrite(path, np.asarray(frames), duration=1000 / fps, loop=0)
    else:
        iio.imwrite(path, np.asarray(frames), fps=fps)
    return path
