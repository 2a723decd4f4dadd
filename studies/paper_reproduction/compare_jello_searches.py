"""The paper's Figures 10-12 on Mr. Jello's jump, plus CMA-ES and PPO, at one budget.

    python studies/paper_reproduction/compare_jello_searches.py [--budget 1500] [--seeds 3] [--searches shc sa ...] [--out runs/compare]

Runs shc, sa, sphc-random, cmaes and ppo for the same number of evaluations over several seeds
(one process per run, all cores), prints a Markdown table of the final best fitness (mean,
min, max), and writes the spread plot and one per-evaluation plot per optimizer.
"""
from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from bsr_gym import optimizers
from bsr_gym.optimizers import plots
from bsr_gym.cli.common import OneLineParser

SEARCHES = ["shc", "sa", "sphc-random", "cmaes", "ppo"]


def run(name: str, seed: int, budget: int, out: Path) -> tuple[str, int, float, float, np.ndarray]:
    # one core per run: the runs themselves fill the cores
    result = optimizers.optimize("BSR/MrJelloJump-v0", name, budget=budget, seed=seed, workers=1, out=out / f"{name}-{seed}")
    return name, seed, result.best_fitness, result.seconds, result.history


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=1500)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--out", default="runs/compare")
    parser.add_argument("--searches", nargs="*", default=SEARCHES, choices=optimizers.available())
    args = parser.parse_args()
    out = Path(args.out)
    with ProcessPoolExecutor(os.cpu_count()) as pool:
        jobs = [pool.submit(run, n, s, args.budget, out) for n in args.searches for s in range(args.seeds)]
        results = [job.result() for job in jobs]
    print(f"| optimizer | best fitness, mean | min | max | seconds per run |  ({args.budget} evaluations, {args.seeds} seeds)")
    print("|---|---|---|---|---|")
    groups = {}
    for name in args.searches:
        mine = [r for r in results if r[0] == name]
        best = np.array([r[2] for r in mine])
        print(f"| {name} | {best.mean():.3f} | {best.min():.3f} | {best.max():.3f} | {np.mean([r[3] for r in mine]):.0f} |")
        groups[name] = [r[4] for r in mine]
        plots.evaluations(mine[0][4], out / f"evaluations_{name}.png", title=f"{name}, seed 0")
    plots.spread(groups, out / "spread.png", title=f"BSR/MrJelloJump-v0, {args.budget} evaluations")
    print(f"plots in {out}/")


if __name__ == "__main__":
    main()
