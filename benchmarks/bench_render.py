"""How long a frame takes with TinyRenderer drawing the ground plane, and with the camera drawing it.

    python benchmarks/bench_render.py [--frames 60]

Each figure (Rex, Bob, Mr. Jello) on its env's camera, in one process: ms per frame of
``Camera.frame`` with PyBullet's plane drawn by TinyRenderer, then with ``ground=`` (the camera
fills the empty pixels with the checker its rays meet), and how many pixels of each frame differ
between the two (the squares' edges). CPU time of this process, the two interleaved.
"""
from __future__ import annotations

import time

import bsr_gym  # noqa: F401  (first: it imports PyBullet without its banner)
import gymnasium as gym
import pybullet as p

from bsr_gym.envs.mr_jello import MassSpringEnv
from bsr_gym.render import Camera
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


if __name__ == "__main__":
    main()
