"""Evaluations per second per core: the numba backend against PyBullet, per mass-spring env.

    python benchmarks/bench_backends.py [--seconds 3] [--envs BSR/MrJelloJump-v0 ...]

One process, one core, measured in one run, interleaved (PyBullet, then numba at batch sizes 1,
16 and 256, repeated ``--rounds`` times; each figure is the best round), so the ratios hold on a
noisy shared machine. An evaluation is everything an optimizer pays for: validation, the
controller's commands, the simulation and the task's fitness. Batch 1 is ``env.step``; batches
are ``env.unwrapped.step_batch``, the call the evaluators make. The compiled loop's share is the
time inside the simulation call, the rest is commands and scoring in numpy.
"""
from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import bsr_gym  # noqa: F401  (registers the BSR/* ids)
from bsr_gym.sim import mass_spring_numba
from bsr_gym.cli.common import OneLineParser

ENVS = ["BSR/MrJelloJump-v0", "BSR/MrJelloTumble-v0", "BSR/MrJelloShuffle-v0", "BSR/WormCrawl-v0"]
BATCHES = (1, 16, 256)


def rate(evaluate, actions: np.ndarray, batch: int, seconds: float) -> float:
    """Evaluations per second of ``evaluate`` over batches of ``batch`` rows, for about ``seconds``."""
    done, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or done == 0:
        rows = np.arange(done, done + batch) % len(actions)
        evaluate(actions[rows])
        done += batch
    return done / (time.perf_counter() - start)


def compiled_share(env, actions: np.ndarray) -> float:
    """Share of a batch-256 evaluation's time spent inside the compiled simulation call."""
    inside = [0.0]
    original = mass_spring_numba._play

    def timed(*args):
        t0 = time.perf_counter()
        original(*args)
        inside[0] += time.perf_counter() - t0

    mass_spring_numba._play = timed
    try:
        start = time.perf_counter()
        env.step_batch(actions[:256])
        total = time.perf_counter() - start
    finally:
        mass_spring_numba._play = original
    return inside[0] / total


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="per figure and round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--envs", nargs="+", default=ENVS)
    args = parser.parse_args()
    print(f"{'env':24} {'PyBullet ev/s':>13} " + " ".join(f"{f'numba b={b}':>12} {'x':>6}" for b in BATCHES)
          + f" {'in compiled loop':>17}")
    for env_id in args.envs:
        pybullet = gym.make(env_id).unwrapped
        numba = gym.make(env_id, backend="numba").unwrapped
        actions = np.random.default_rng(0).uniform(-1, 1, (512, pybullet.genome.size))
        numba.step_batch(actions[:2])  # compile (or load the cache) before timing
        runs = {"pybullet": lambda x: [pybullet.step(a) for a in x], 1: lambda x: numba.step(x[0])}
        runs.update({b: numba.step_batch for b in BATCHES if b > 1})
        best = {name: 0.0 for name in runs}
        for _ in range(args.rounds):
            for name, evaluate in runs.items():
                best[name] = max(best[name], rate(evaluate, actions, 1 if name == "pybullet" else name, args.seconds))
        share = compiled_share(numba, actions)
        print(f"{env_id:24} {best['pybullet']:13.1f} "
              + " ".join(f"{best[b]:12.1f} {best[b] / best['pybullet']:6.1f}" for b in BATCHES) + f" {share:17.0%}")
        pybullet.close()
        numba.close()


if __name__ == "__main__":
    main()
