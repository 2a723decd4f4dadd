"""Evaluations per second with 1 and 2 worker processes (and Ray, when installed), one run.

    python benchmarks/bench_workers.py [--evaluations 240] [--env BSR/MrJelloJump-v0]

Batches of ``--batch`` random controllers (what an optimizer asks for at once; CMA-ES asks 20), warm workers (process
start-up is excluded: it is paid once per run, not per evaluation). Prints each rate and its
ratio to one worker.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from bsr_gym.optimizers.evaluation import make_evaluator


def rate(env_id: str, workers: int, batches: np.ndarray, executor: str = "process") -> float:
    evaluator = make_evaluator(env_id, workers, executor=executor)
    try:
        evaluator(batches[0])  # start and warm the workers
        start = time.perf_counter()
        for batch in batches:
            evaluator(batch)
        return batches.shape[0] * batches.shape[1] / (time.perf_counter() - start)
    finally:
        evaluator.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluations", type=int, default=240)
    parser.add_argument("--env", default="BSR/MrJelloJump-v0")
    parser.add_argument("--batch", type=int, default=20, help="candidates per ask (CMA-ES asks 20 here)")
    args = parser.parse_args()
    import gymnasium as gym

    import bsr_gym  # noqa: F401

    size = gym.make(args.env).action_space.shape[0]
    batches = np.random.default_rng(0).uniform(-1, 1, (args.evaluations // args.batch, args.batch, size))
    one = rate(args.env, 1, batches)
    two = rate(args.env, 2, batches)
    print(f"{args.env}: 1 worker {one:.1f} eval/s, 2 workers {two:.1f} eval/s ({two / one:.2f}x)")
    try:
        import ray

        on_ray = rate(args.env, 2, batches, executor="ray")
        ray.shutdown()
        print(f"{args.env}: Ray, 2 CPUs {on_ray:.1f} eval/s ({on_ray / one:.2f}x)")
    except ImportError:
        print("(Ray not installed: pip install 'bsr-gym[ray]')")


if __name__ == "__main__":
    main()
