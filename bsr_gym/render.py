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
FAR = 50.0  # m: the far plane; TinyRenderer draws nothing beyond it (the white sky)


# The ground's checker as TinyRenderer draws PyBullet's plane under its default light: 1 m squares,
# light where floor(x) + floor(y) is odd; the sky beyond the far plane is white.
LIGHT_SQUARE, DARK_SQUARE = np.array((239, 239, 239), np.uint8), np.array((162, 186, 239), np.uint8)


class Camera:
    """A camera that follows a target point from a fixed direction.

    ``ground``: the world's ground plane (its body id), drawn by the camera instead of TinyRenderer,
    which spends most of a frame filling the plane's pixels (27 ms of a 320 x 240 frame, the figure
    4 ms): the plane is made invisible to the renderer and every pixel where nothing else was drawn
    gets the checker square its ray meets on z = 0 (``benchmarks/bench_render.py``). Not for a GUI
    client, whose window would lose its ground.
    """

    def __init__(self, client: int, distance: float = 2.5, yaw: float = 40.0, pitch: float = -20.0,
                 width: int = WIDTH, height: int = HEIGHT, ground: int | None = None) -> None:
        self.client, self.distance, self.yaw, self.pitch = client, distance, yaw, pitch
        self.width, self.height = width, height
        self.projection = p.computeProjectionMatrixFOV(fov=50, aspect=width / height, nearVal=0.05, farVal=FAR)
        self.ground, self._rays = ground, None
        if ground is not None:
            p.changeVisualShape(ground, -1, rgbaColor=[1.0, 1.0, 1.0, 0.0], physicsClientId=client)

    def frame(self, target: Sequence[float]) -> np.ndarray:
        """(height, width, 3) uint8 image looking at ``target``."""
        view = p.computeViewMatrixFromYawPitchRoll(cameraTargetPosition=list(target), distance=self.distance,
                                                   yaw=self.yaw, pitch=self.pitch, roll=0, upAxisIndex=2)
        _, _, rgba, _, drawn = p.getCameraImage(self.width, self.height, view, self.projection,
                                                renderer=p.ER_TINY_RENDERER, physicsClientId=self.client)
        image = np.reshape(np.asarray(rgba, np.uint8), (self.height, self.width, 4))[:, :, :3].copy()
        if self.ground is not None:
            self._draw_ground(image, np.reshape(np.asarray(drawn, np.int32), (self.height, self.width)) < 0, view)
        return image

    def _draw_ground(self, image: np.ndarray, empty: np.ndarray, view) -> None:
        """Give the ``empty`` pixels whose rays meet z = 0 within the far plane their checker square."""
        matrix = np.reshape(view, (4, 4)).T  # OpenGL's matrices are column-major
        eye = -matrix[:3, :3].T @ matrix[:3, 3]
        if self._rays is None:  # the camera turns with nothing: each pixel's ray keeps its direction
            self._rays = self._directions(matrix)
        dx, dy, inverse_dz, depth = self._rays
        s = inverse_dz * -eye[2]  # along the ray to the ground (negative: it points up)
        ground = empty & (s > 0) & (s * depth < FAR)
        x, y = s * dx, s * dy
        x += eye[0]
        y += eye[1]
        x = np.floor(x, out=x) + np.floor(y, out=y)
        light = np.remainder(x, 2.0, out=x) == 1.0
        np.copyto(image, LIGHT_SQUARE, where=(ground & light)[..., None])
        np.copyto(image, DARK_SQUARE, where=(ground & ~light)[..., None])

    def _directions(self, view: np.ndarray) -> tuple[np.ndarray, ...]:
        """Per pixel: its ray's direction (x, y), 1 / its z where it points down (else 0) and its depth
        along the camera's axis per unit of it, from the pixel's point on the near and far planes
        (TinyRenderer puts pixel (u, v) at 2 u / width - 1, 1 - 2 (v + 1) / height)."""
        u, v = np.meshgrid(np.arange(self.width, dtype=float), np.arange(self.height, dtype=float))
        ndc = np.stack([2.0 * u / self.width - 1.0, 1.0 - 2.0 * (v + 1.0) / self.height], axis=-1).reshape(-1, 2)
        unproject = np.linalg.inv(np.reshape(self.projection, (4, 4)).T @ view)
        ends = [np.column_stack([ndc, np.full(len(ndc), z), np.ones(len(ndc))]) @ unproject.T for z in (-1.0, 1.0)]
        near, far = (end[:, :3] / end[:, 3:] for end in ends)
        direction = (far - near).reshape(self.height, self.width, 3)
        axis = -view[2, :3]  # the camera looks along its -z
        down = direction[..., 2] < 0
        inverse_dz = np.divide(1.0, direction[..., 2], out=np.zeros(down.shape), where=down)
        return direction[..., 0], direction[..., 1], inverse_dz, direction @ axis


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
        _write_gif(np.asarray(frames), path, fps)
    else:
        iio.imwrite(path, np.asarray(frames), fps=fps)
    return path


GIF_PALETTE_FRAMES = 16  # frames, spread over the motion, whose colours make the GIF's one palette


def _write_gif(frames: np.ndarray, path: Path, fps: int) -> None:
    """One palette for the whole GIF, from a sample of its frames, and every frame mapped onto it.

    TinyRenderer's flat shading gives a motion a few hundred colours at most: when the sample has
    256 or fewer, they are the palette, else Pillow's median cut of the sample picks 256. Pillow
    maps each pixel onto the palette through its colour cache, so a pixel may come back a few
    levels off (at most 5 of 255 on the shipped motions, 9 on Mr. Jello's 429 colours;
    ``benchmarks/bench_render.py``). Quantizing each frame on its own, Pillow's default, took 3
    to 4 times as long and wrote a palette per frame (a quarter larger file).
    """
    from PIL import Image

    sample = frames[np.unique(np.linspace(0, len(frames) - 1, GIF_PALETTE_FRAMES).astype(int))]
    packed = sample[..., 0].astype(np.int64) << 16 | sample[..., 1].astype(np.int64) << 8 | sample[..., 2]
    colours = np.unique(packed)
    if len(colours) <= 256:
        rgb = np.stack([colours >> 16, colours >> 8 & 255, colours & 255], axis=-1)
        palette = Image.new("P", (1, 1))
        palette.putpalette(np.concatenate([rgb, np.repeat(rgb[:1], 256 - len(rgb), axis=0)]).astype(np.uint8).ravel().tolist())
    else:
        palette = Image.fromarray(np.concatenate(sample, axis=0)).quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(frame).quantize(palette=palette, dither=Image.Dither.NONE) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=1000 / fps, loop=0)
