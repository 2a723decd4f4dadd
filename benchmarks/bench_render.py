"""How long a frame takes with TinyRenderer drawing the ground plane and with the camera drawing it, and a GIF's writing.

    python benchmarks/bench_render.py [--frames 60]

Each figure (Rex, Bob, Mr. Jello) on its env's camera, in one process: ms per frame of
``Camera.frame`` with PyBullet's plane drawn by TinyRenderer, then with ``ground=`` (the camera
fills the empty pixels with the checker its rays meet), and how many pixels of each frame differ
between the two (the squares' edges). CPU time of this process, the two interleaved. Then, for
each figure's shipped controller's motion as a GIF (its frames, at most ``--frames`` of them): ms
per frame to write it with a palette per frame (imageio's default, Pillow quantizing each frame)
and with ``write_video``'s one palette, the files' sizes and the largest difference of a decoded
pixel from the frame.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import bsr_gym  # noqa: F401  (first: it imports PyBullet without its banner)
import gymnasium as gym
import imageio.v3 as iio
import numpy as np
import pybullet as p

from bsr_gym import pretrained
from bsr_gym.envs.mr_jello import MassSpringEnv
from bsr_gym.render import Camera, write_video
from bsr_gym.scenarios import Ground
from bsr_gym.cli.common import OneLineParser

FIGURES = ("BSR/RexWalk-v0", "BSR/BobBiped-v0", "BSR/MrJelloJump-v0")


def cameras(env_id: str):
    """The env's world, a target near its figure, and a camera of each kind on that world."""
    env = gym.make(env_id, render_mode="rgb_array").unwrapped
    env.reset(seed=0)
    env.render()  # builds the env's own camera (and, for a lattice, its painter)
    drawn = env._painter if isinstance(env, MassSpringEnv) else env._stage(Ground())  # what its frames are drawn on
    world, camera = drawn.world, drawn.camera
    tiny = Camera(world.client, distance=camera.distance)  # draws whatever the renderer is given
    target = (0.3, 0.2, 0.5)
    return env, world, camera, tiny, target


def measure(env_id: str, frames: int) -> tuple[float, float, int]:
    """ms per frame with TinyRenderer's plane and with the camera's ground, and the most pixels that differ."""
    env, world, camera, tiny, target = cameras(env_id)
    p.changeVisualShape(world.ground, -1, rgbaColor=[1, 1, 1, 1], physicsClientId=world.client)  # the plane, drawn
    theirs, spent, differing = [], [0.0, 0.0], 0
    for _ in range(frames):
        started = time.process_time()
        theirs.append(tiny.frame(target))
        spent[0] += time.process_time() - started
    p.changeVisualShape(world.ground, -1, rgbaColor=[1, 1, 1, 0], physicsClientId=world.client)  # drawn by the camera
    for k in range(frames):
        started = time.process_time()
        ours = camera.frame(target)
        spent[1] += time.process_time() - started
        differing = max(differing, int((ours != theirs[k]).any(-1).sum()))
    env.close()
    return spent[0] / frames * 1e3, spent[1] / frames * 1e3, differing


def motion_frames(env_id: str, most: int) -> np.ndarray:
    """The frames of the env's shipped controller's motion, at most ``most``."""
    shipped = pretrained.for_env(env_id)
    env = gym.make(env_id, render_mode="rgb_array_list", **shipped.env_kwargs)
    env.reset(seed=0)
    env.step(shipped.x)
    frames = np.asarray(env.render())[:most]
    env.close()
    return frames


def gif_costs(frames: np.ndarray) -> tuple[float, float, int, int, int]:
    """ms per frame writing ``frames`` as a GIF with a palette per frame and with one palette, the
    two files' bytes, and the largest difference of a pixel of the one-palette GIF from its frame."""
    with tempfile.TemporaryDirectory() as folder:
        each, one = Path(folder, "each.gif"), Path(folder, "one.gif")
        started = time.process_time()
        iio.imwrite(each, frames, duration=1000 / 30, loop=0)
        middle = time.process_time()
        write_video(frames, one)
        ended = time.process_time()
        decoded = iio.imread(one, index=None)[..., :3]
        error = int(np.abs(decoded.astype(int) - frames).max())
        return ((middle - started) / len(frames) * 1e3, (ended - middle) / len(frames) * 1e3, each.stat().st_size,
                one.stat().st_size, error)


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60, help="frames timed per figure and way")
    args = parser.parse_args()
    if args.frames < 1:
        parser.exit(2, f"bench_render: --frames must be 1 or more, got {args.frames}\n")
    print(f"{'env':22s} {'TinyRenderer ms':>15s} {'camera ms':>10s} {'ratio':>6s} {'pixels differing':>17s}")
    for env_id in FIGURES:
        theirs, ours, differing = measure(env_id, args.frames)
        print(f"{env_id:22s} {theirs:15.1f} {ours:10.1f} {theirs / ours:6.2f} {differing:11d} of {320 * 240}")
    print(f"\n{'GIF of those frames':22s} {'palette each ms':>15s} {'one ms':>7s} {'ratio':>6s} {'bytes each':>11s} "
          f"{'bytes one':>10s} {'max error':>9s}")
    for env_id in FIGURES:
        each, one, size_each, size_one, error = gif_costs(motion_frames(env_id, args.frames))
        print(f"{env_id:22s} {each:15.2f} {one:7.2f} {each / one:6.2f} {size_each:11d} {size_one:10d} {error:9d}")


if __name__ == "__main__":
    main()
