"""Timing of evaluations: wall time per evaluation and the share spent inside stepSimulation.

Used by ``bsr-gym bench`` and the scripts in benchmarks/.
"""
from __future__ import annotations

import statistics
import time

import numpy as np


def measure(env, actions: np.ndarray) -> tuple[float, float, float]:
    """(median ms per evaluation, ms in stepSimulation per evaluation, share of time outside it).

    The first figure comes from plain evaluations; the split from a second pass with the timed
    stepper (whose own overhead lands on the outside share, so that share is an upper bound).
    """
    walls = []
    for a in actions:
        start = time.perf_counter()
        env.evaluate(a)
        walls.append(time.perf_counter() - start)
    env.world.step_seconds = 0.0
    start = time.perf_counter()
    for a in actions:
        env.evaluate(a, timed=True)
    timed_wall = time.perf_counter() - start
    inside = env.world.step_seconds
    return statistics.median(walls) * 1e3, inside / len(actions) * 1e3, 1 - inside / timed_wall


def bench_envs(env_ids, evaluations: int = 10, seed: int = 0) -> list[tuple[str, float, float, float]]:
    """(env id, ms per evaluation, ms in stepSimulation, share outside) for random controllers."""
    import gymnasium as gym

    rows = []
    rng = np.random.default_rng(seed)
    for env_id in env_ids:
        env = gym.make(env_id).unwrapped
        actions = rng.uniform(-1, 1, (evaluations, env.genome.size))
        env.evaluate(actions[0])  # warm-up
        rows.append((env_id, *measure(env, actions)))
        env.close()
    return rows
