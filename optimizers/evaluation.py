"""Evaluators: run a batch of controllers through an env, serially or in worker processes.

Each worker process holds its own env (and so its own PyBullet client). Results come back in the
order of the batch, and an evaluation does not depend on which process ran it, so the number of
workers never changes a run's outcome.
"""
from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import gymnasium as gym
import numpy as np


def make_env(env_id: str, env_kwargs: dict | None = None) -> gym.Env:
    import bsr_gym  # noqa: F401  (registers the ids in a fresh worker process)

    return gym.make(env_id, **(env_kwargs or {}))


def evaluate(env: gym.Env, x: np.ndarray) -> tuple[float, dict[str, Any]]:
    """One evaluation through the public step API (validation included)."""
    _, fitness, _, _, info = env.step(x)
    return float(fitness), info


class SerialEvaluator:
    """Evaluates in this process."""

    def __init__(self, env_id: str, env_kwargs: dict | None = None) -> None:
        self.env = make_env(env_id, env_kwargs)
        self.env.reset(seed=0)

    def __call__(self, batch: np.ndarray) -> tuple[list[float], list[dict]]:
        results = [evaluate(self.env, x) for x in batch]
        return [r[0] for r in results], [r[1] for r in results]

    def close(self) -> None:
        self.env.close()


_worker_env: gym.Env | None = None


def _init_worker(env_id: str, env_kwargs: dict | None) -> None:
    global _worker_env
    _worker_env = make_env(env_id, env_kwargs)
    _worker_env.reset(seed=0)


def _evaluate_in_worker(x: np.ndarray) -> tuple[float, dict[str, Any]]:
    return evaluate(_worker_env, x)


class ProcessEvaluator:
    """Evaluates in ``workers`` spawned processes, one env each."""

    def __init__(self, env_id: str, workers: int, env_kwargs: dict | None = None) -> None:
        self.pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=mp.get_context("spawn"),
            initializer=_init_worker, initargs=(env_id, env_kwargs),
        )

    def __call__(self, batch: np.ndarray) -> tuple[list[float], list[dict]]:
        results = list(self.pool.map(_evaluate_in_worker, list(batch)))
        return [r[0] for r in results], [r[1] for r in results]

    def close(self) -> None:
        self.pool.shutdown(cancel_futures=True)


def make_evaluator(env_id: str, workers: int, env_kwargs: dict | None = None):
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    return SerialEvaluator(env_id, env_kwargs) if workers == 1 else ProcessEvaluator(env_id, workers, env_kwargs)
