"""Time-based against sensor BSR controllers on Rex (stable) and Bob (unstable): the paper's
Figures 3 and 4 and its finding that sensors lose on stable figures and win on Bob.

    python studies/paper_reproduction/time_vs_sensor.py [--budget 1500] [--seeds 3] [--out runs/time-vs-sensor]

The same search (population hill climbing, Figure 2, with a population scaled to the budget),
the same budget and seeds for both controller kinds; prints a Markdown table of the best fitness
(mean, min, max over seeds) and writes one spread plot per figure.
"""
from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from bsr_gym import optimizers
from bsr_gym.optimizers import plots
from bsr_gym.cli.common import OneLineParser

CASES = [("BSR/RexWalk-v0", "time"), ("BSR/RexWalk-v0", "sensor"), ("BSR/BobBiped-v0", "time"), ("BSR/BobBiped-v0", "sensor")]


def run(env_id: str, kind: str, seed: int, budget: int, out: Path):
    result = optimizers.optimize(env_id, "sphc", budget=budget, seed=seed, workers=1, initial=max(budget // 8, 20),
                                 population=max(budget // 40, 10), env_kwargs={"controller": kind},
                                 out=out / f"{env_id.split('/')[1]}-{kind}-{seed}")
    return env_id, kind, seed, result.best_fitness, result.best_info, result.history


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=1500)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--out", default="runs/time-vs-sensor")
    args = parser.parse_args()
    out = Path(args.out)
    with ProcessPoolExecutor(os.cpu_count()) as pool:
        jobs = [pool.submit(run, e, k, s, args.budget, out) for e, k in CASES for s in range(args.seeds)]
        results = [job.result() for job in jobs]
    print(f"| env | controller | best fitness, mean | min | max | forward of the best (m) | fell |  ({args.budget} evaluations, {args.seeds} seeds)")
    print("|---|---|---|---|---|---|---|")
    for env_id, kind in CASES:
        mine = [r for r in results if r[0] == env_id and r[1] == kind]
        best = np.array([r[3] for r in mine])
        top = mine[int(np.argmax(best))][4]
        print(f"| {env_id} | {kind} | {best.mean():.3f} | {best.min():.3f} | {best.max():.3f} | {top['forward']:.2f} | {bool(top['fell'])} |")
    for env_id in sorted({e for e, _ in CASES}):
        groups = {kind: [r[5] for r in results if r[0] == env_id and r[1] == kind] for _, kind in CASES if _ == env_id}
        plots.spread(groups, out / f"{env_id.split('/')[1]}.png", title=f"{env_id}: time-based vs sensor BSR")
    print(f"plots in {out}/")


if __name__ == "__main__":
    main()
