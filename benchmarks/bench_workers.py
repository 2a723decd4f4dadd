"""Evaluations per second with 1 and 2 worker processes and 2 Ray actors, measured in one run.

    python benchmarks/bench_workers.py [--evaluations 240] [--batch 20] [--rounds 3] [--env BSR/MrJelloJump-v0]

Batches of ``--batch`` random controllers (what an optimizer asks for at once; CMA-ES asks 20 of
Mr. Jello), warm workers (start-up is paid once per run, not per evaluation). The evaluators are
built once and measured in interleaved rounds; each figure is the best round, so the ratios hold
on a noisy shared machine. Beside the evaluators of bsr_gym.optimizers it times one Ray task per
evaluation (workers caching their env), the design the Ray evaluator had before its actors,
for the before/after figure.
"""
from __future__ import annotations

import time

import numpy as np

from bsr_gym.optimizers.evaluation import make_evaluator, make_env, evaluate
from bsr_gym.cli.common import OneLineParser

_cached = {}


def _one_task(env_id: str, x: np.ndarray):
    if env_id not in _cached:
        _cached[env_id] = make_env(env_id)
    return evaluate(_cached[env_id], x)


class PerTaskRay:
    """One Ray task per evaluation, each worker process caching its env (the earlier RayEvaluator)."""

    def __init__(self, env_id: str) -> None:
        import ray

        self.ray, self.env_id = ray, env_id
        self.task = ray.remote(num_cpus=1)(_one_task)

    def __call__(self, batch):
        return self.ray.get([self.task.remote(self.env_id, x) for x in batch])

    def close(self) -> None:
        pass


def rate(evaluator, batches: np.ndarray) -> float:
    start = time.perf_counter()
    for batch in batches:
        evaluator(batch)
    return batches.shape[0] * batches.shape[1] / (time.perf_counter() - start)


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluations", type=int, default=240)
    parser.add_argument("--env", default="BSR/MrJelloJump-v0")
    parser.add_argument("--batch", type=int, default=20, help="candidates per ask (CMA-ES asks 20 here)")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    import gymnasium as gym

    import bsr_gym  # noqa: F401

    size = gym.make(args.env).action_space.shape[0]
    batches = np.random.default_rng(0).uniform(-1, 1, (args.evaluations // args.batch, args.batch, size))
    evaluators = {"1 worker": make_evaluator(args.env, 1), "2 processes": make_evaluator(args.env, 2)}
    try:
        import ray

        # 4 logical CPUs: 2 for the actors, 2 for the per-task design's tasks while the actors live
        ray.init(address="local", num_cpus=4, include_dashboard=False, log_to_driver=False, configure_logging=False)
        evaluators["2 Ray actors"] = make_evaluator(args.env, 2, executor="ray")
        evaluators["2 Ray, a task per evaluation"] = PerTaskRay(args.env)
    except ImportError:
        print("(Ray not installed: pip install 'bsr-gym[ray]')")
    for evaluator in evaluators.values():
        evaluator(batches[0])  # start and warm every worker
        evaluator(batches[1])
    best = {name: 0.0 for name in evaluators}
    for _ in range(args.rounds):
        for name, evaluator in evaluators.items():
            best[name] = max(best[name], rate(evaluator, batches))
    one = best["1 worker"]
    for name, value in best.items():
        print(f"{args.env} batch {args.batch}: {name:30s} {value:7.1f} eval/s ({value / one:.2f}x)")
    for evaluator in evaluators.values():
        evaluator.close()


if __name__ == "__main__":
    main()
