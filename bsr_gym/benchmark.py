"""Timing of evaluations: wall time per evaluation and the share spent inside stepSimulation.

Used by ``bsr-gym bench`` and the scripts in benchmarks/.
"""
from __future__ import annotations

import time

import numpy as np


def measure(env, actions: np.ndarray) -> tuple[float, float, float]:
    """(median ms per evaluation, ms in stepSimulation per evaluation, share of time outside it),
    the last two NaN for an engine without PyBullet (the numba backend); all from one pass with the timed stepper, so the three figures agree with each other (the
    timer's own cost, two clock reads per step, lands on the outside share: an upper bound)."""
    walls, inside = [], []
    for a in actions:
        world = env.world  # None: an engine without PyBullet (the numba backend), nothing inside it
        if world is not None:
            world.step_seconds = 0.0
        start = time.perf_counter()
        env.evaluate(a, timed=True)
        walls.append(time.perf_counter() - start)
        inside.append(world.step_seconds if world is not None else np.nan)
    k = int(np.argsort(walls)[len(walls) // 2])  # the median evaluation, and its own split
    return walls[k] * 1e3, inside[k] * 1e3, 1 - inside[k] / walls[k]


def bench_envs(env_ids, evaluations: int = 10, seed: int = 0, env_kwargs: dict | None = None
               ) -> list[tuple[str, float, float, float]]:
    """(env id, ms per evaluation, ms in stepSimulation, share outside) for random controllers."""
    import gymnasium as gym

    rows = []
    rng = np.random.default_rng(seed)
    for env_id in env_ids:
        env = gym.make(env_id, **(env_kwargs or {})).unwrapped
        actions = rng.uniform(-1, 1, (evaluations, env.genome.size))
        env.evaluate(actions[0])  # warm-up
        rows.append((env_id, *measure(env, actions)))
        env.close()
    return rows
