"""A per-step agent's twins in this process or each in its own: wall and CPU time of one run.

    python benchmarks/bench_vec_env.py [--steps 40000] [--n-envs 16]

PPO with the study's settings (rl-baselines3-zoo's AntBulletEnv-v0: 16 envs, VecNormalize, gSDE,
256-256 networks, n_steps 512) learns Rex's twin for ``--steps`` simulation steps twice, with
``vec_env="dummy"`` and ``vec_env="subproc"``. Printed: wall seconds, CPU seconds (the run's
processes, the twins' included) and the wall ratio, measured in one run, and whether the two
histories are the same floats (they must be). On 2 cores the gain is bounded by the learner's
own share of the time (its gradient steps are serial).
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import bsr_gym  # noqa: F401
from bsr_gym import optimizers
from bsr_gym.optimizers.agents.agent_presets import zoo_hyperparameters
from bsr_gym.cli.common import OneLineParser

ZOO_PPO = {key: value for key, value in zoo_hyperparameters("ppo").items() if key != "n_envs"}  # n_envs: --n-envs


def main() -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40_000, help="simulation steps per run")
    parser.add_argument("--n-envs", type=int, default=16, help="twins")
    args = parser.parse_args()
    if args.steps < 1 or args.n_envs < 1:
        parser.exit(2, f"bench_vec_env: --steps and --n-envs must be 1 or more, got {args.steps}, {args.n_envs}\n")
    runs = {}
    with tempfile.TemporaryDirectory() as folder:
        for kind in ("dummy", "subproc"):
            started = time.perf_counter()
            result = optimizers.optimize("BSR/RexWalkControl-v0", "ppo", steps=args.steps, seed=0, n_envs=args.n_envs,
                                         vec_env=kind, out=Path(folder) / kind, **ZOO_PPO)
            runs[kind] = (time.perf_counter() - started, float(result.history["cpu"][-1]), result.history)
            print(f"{kind:8s} wall {runs[kind][0]:6.1f} s  cpu {runs[kind][1]:6.1f} s  "
                  f"{len(result.history)} episodes", flush=True)
    same = all(np.array_equal(runs["dummy"][2][column], runs["subproc"][2][column]) for column in ("fitness", "steps"))
    print(f"subproc / dummy wall: {runs['subproc'][0] / runs['dummy'][0]:.2f}x; the same history: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
