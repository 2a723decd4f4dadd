"""Would MuJoCo pay for the mass-spring lattices? MuJoCo stepping Mr. Jello's cube (8 free point
masses, 24 springs as spatial tendons) against the numba backend's whole evaluation, one run.

    python benchmarks/mujoco_lattice.py

The MuJoCo model is only the physics, with no controller, fitness or contact friction matched to
PyBullet's: a lower bound of what a MuJoCo backend for the lattices would cost per physics step.
"""
from __future__ import annotations

import itertools
import time

import gymnasium as gym
import mujoco
import numpy as np

import bsr_gym  # noqa: F401


def lattice_model(time_step: float) -> mujoco.MjModel:
    corners = np.array(list(itertools.product([0.0, 0.5], repeat=3))) + (0.0, 0.0, 0.3)
    bodies = "".join(f'<body name="m{i}" pos="{x} {y} {z}"><freejoint/><geom type="sphere" size="0.03" mass="0.125"/>'
                     f'<site name="s{i}"/></body>' for i, (x, y, z) in enumerate(corners))
    pairs = list(itertools.combinations(range(8), 2))[:24]
    springs = "".join(f'<spatial stiffness="500" damping="5" springlength="{float(np.linalg.norm(corners[i] - corners[j]))!r}">'
                      f'<site site="s{i}"/><site site="s{j}"/></spatial>' for i, j in pairs)
    return mujoco.MjModel.from_xml_string(f'<mujoco><option timestep="{time_step!r}" integrator="Euler"/><worldbody>'
                                          f'<geom type="plane" size="0 0 1"/>{bodies}</worldbody>'
                                          f'<tendon>{springs}</tendon></mujoco>')


def main() -> None:
    env = gym.make("BSR/MrJelloJump-v0", backend="numba").unwrapped
    dt = env.physics.time_step
    model = lattice_model(dt)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (200, *env.action_space.shape))
    env.evaluate(actions[0])  # compiled
    start = time.perf_counter()
    steps = sum(env.evaluate(x)[1]["steps"] for x in actions)
    numba_us = 1e6 * (time.perf_counter() - start) / steps
    start = time.perf_counter()
    for _ in range(steps // 10):
        mujoco.mj_step(model, data)
    mujoco_us = 1e6 * (time.perf_counter() - start) / (steps // 10)
    print(f"numba, a whole evaluation: {numba_us:6.2f} us per physics step")
    print(f"MuJoCo, mj_step alone:     {mujoco_us:6.2f} us per physics step ({mujoco_us / numba_us:.0f}x numba's)")


if __name__ == "__main__":
    main()
