"""Shared timing helper of the benchmarks: wall time per evaluation and the share inside stepSimulation."""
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
