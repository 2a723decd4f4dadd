"""How closely the numba backend reproduces PyBullet, per mass-spring task.

    python benchmarks/backend_agreement.py [--random 200] [--searched 200] [--budget 3000]

For each task (Mr. Jello's jump, tumble, shuffle; the worm's crawl) it scores on both backends:
the shipped controller, ``--random`` uniform random controllers, and ``--searched`` controllers
taken evenly from a CMA-ES search run on the numba backend (so they span random to good, and
include the contact-rich motions a search drives toward). Printed per task: the distribution of
the fitness difference and of the largest centre-of-mass distance between the two paths over the
whole motion, Spearman's rank correlation of fitness, and the search's best controller re-scored
on PyBullet and checked against the task's bars. The tolerances in tests/test_backends.py and
docs/backends.md come from this table.
"""
from __future__ import annotations

import json
import time

import gymnasium as gym
import numpy as np
from scipy.stats import spearmanr

import bsr_gym  # noqa: F401  (registers the BSR/* ids)
from bsr_gym import optimizers
from bsr_gym.metrics import motion_report
from bsr_gym.pretrained import load
from bsr_gym.cli.common import OneLineParser

TASKS = {"jump": ("BSR/MrJelloJump-v0", "jello-jump"), "tumble": ("BSR/MrJelloTumble-v0", "jello-tumble"),
         "shuffle": ("BSR/MrJelloShuffle-v0", "jello-shuffle"), "crawl": ("BSR/WormCrawl-v0", "worm-crawl")}


def searched(env, budget: int, count: int, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    """``count`` candidates spread evenly over a CMA-ES run of ``budget`` evaluations on ``env``
    (numba backend), the run's best controller and its fitness."""
    opt = optimizers.make("cmaes", env.genome, seed=seed, budget=budget)
    seen = []
    while opt.evaluations < budget:
        x = opt.ask(opt.batch_size)
        fitness, _ = env.step_batch(x)
        opt.tell(x, fitness)
        seen.append(x)
    seen = np.concatenate(seen)
    pick = np.linspace(0, len(seen) - 1, count).round().astype(int)
    return seen[pick], opt.best_x, opt.best_fitness


def paths(env, vectors: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Fitness and centre-of-mass path of each controller, one at a time."""
    fitness, coms = [], []
    for x in vectors:
        f, _ = env.evaluate(x)
        fitness.append(f)
        coms.append(env.last_trajectory.com)
    return np.array(fitness), coms


def compare(task: str, args) -> dict:
    env_id, shipped = TASKS[task]
    pybullet, numba = gym.make(env_id).unwrapped, gym.make(env_id, backend="numba").unwrapped
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    picked, best_x, best_numba = searched(numba, args.budget, args.searched, args.seed)
    search_seconds = time.perf_counter() - start
    groups = {"shipped": load(shipped).x[None], "random": rng.uniform(-1, 1, (args.random, numba.genome.size)),
              "searched": picked}
    rows = {}
    for name, vectors in groups.items():
        f_pb, com_pb = paths(pybullet, vectors)
        f_nb, com_nb = paths(numba, vectors)
        gap = np.array([np.linalg.norm(a[: min(len(a), len(b))] - b[: min(len(a), len(b))], axis=1).max()
                        for a, b in zip(com_pb, com_nb)])
        rows[name] = {"fitness_pybullet": f_pb, "fitness_numba": f_nb, "com_gap": gap}
    everything = {k: np.concatenate([r[k] for r in rows.values()]) for k in rows["random"]}
    rho = spearmanr(everything["fitness_pybullet"], everything["fitness_numba"]).statistic
    report = motion_report(env_id, best_x)
    return {"task": task, "rows": rows, "spearman": float(rho), "best_numba": best_numba,
            "best_pybullet": report.fitness, "best_passes": report.passed, "checks": report.lines(),
            "search_seconds": search_seconds}


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=200)
    parser.add_argument("--searched", type=int, default=200)
    parser.add_argument("--budget", type=int, default=3000, help="CMA-ES evaluations on the numba backend")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--json", help="also write the figures to this file")
    args = parser.parse_args()
    out = {}
    print(f"{'task':8} {'group':9} {'n':>4} {'|df| median':>12} {'|df| 99%':>10} {'|df| max':>10} "
          f"{'com gap median':>15} {'com gap max':>12}")
    for task in args.tasks:
        result = compare(task, args)
        for name, row in result["rows"].items():
            df = np.abs(row["fitness_pybullet"] - row["fitness_numba"])
            gap = row["com_gap"]
            print(f"{task:8} {name:9} {len(df):4d} {np.median(df):12.2e} {np.quantile(df, 0.99):10.2e} {df.max():10.2e} "
                  f"{np.median(gap):15.2e} {gap.max():12.2e}")
        print(f"{task:8} Spearman rank correlation of fitness over all {sum(len(r['com_gap']) for r in result['rows'].values())}"
              f" controllers: {result['spearman']:.6f}")
        print(f"{task:8} CMA-ES {args.budget} evaluations on numba ({result['search_seconds']:.1f} s): best "
              f"{result['best_numba']:.4f}, on PyBullet {result['best_pybullet']:.4f}, bars "
              f"{'passed' if result['best_passes'] else 'FAILED'}")
        for line in result["checks"]:
            print(f"{task:8} {line}")
        out[task] = {"spearman": result["spearman"], "best_numba": result["best_numba"],
                     "best_pybullet": result["best_pybullet"], "best_passes": result["best_passes"],
                     **{f"{name}_max_abs_df": float(np.abs(r["fitness_pybullet"] - r["fitness_numba"]).max())
                        for name, r in result["rows"].items()},
                     **{f"{name}_max_com_gap": float(r["com_gap"].max()) for name, r in result["rows"].items()}}
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(out, handle, indent=1)


if __name__ == "__main__":
    main()
