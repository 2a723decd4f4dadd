"""The fixed-target levels of a bsr-bench suite: ten fitnesses per task, evenly spaced from random
search's level to the best recorded, printed as the ``targets = [...]`` line of each task.

    python benchmarks/suite_targets.py quick                  # from the suite's shipped references
    python benchmarks/suite_targets.py standard --random 200  # no references yet: random search's best
                                                              # of 200 and the best shipped controller played

With references, random search's level is its median best at the full budget and the best
recorded is the highest final best of any reference's run; without, random search's best of
``--random`` evaluations (seed 0) and the best of the env's shipped controllers played on the task;
a policy-search task (no controller ships for one) takes the best of its motion's BSR task in the suite.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from bsr_gym import optimizers, pretrained
from bsr_gym.suites import load_suite, references
from bsr_gym.cli.common import OneLineParser


def levels(low: float, high: float, n: int = 10) -> list[float]:
    """``n`` levels from ``low`` to ``high``, 4 significant digits, strictly increasing."""
    if not high > low:
        raise ValueError(f"the best recorded ({high}) is not above random search's level ({low})")
    out = []
    for value in np.linspace(low, high, n):
        rounded = float(f"{value:.4g}")
        if not out or rounded > out[-1]:
            out.append(rounded)
    return out


def best_shipped(task) -> float:
    """The best fitness of the shipped controllers of the task's env, each played on the task (its
    keywords: engine, horizon, scenarios; a controller found after a prelude plays from rest here)."""
    import gymnasium as gym

    env = gym.make(task.env, **task.env_kwargs).unwrapped
    try:
        played = [env.step(c.x)[1] for c in map(pretrained.load, pretrained.names())
                  if c.env_id == task.env and c.x is not None and np.shape(c.x) == env.action_space.shape]
    finally:
        env.close()
    return max(played, default=-math.inf)


def same_motion_best(task, suite, highs: dict[str, float]) -> float:
    """The best recorded of the suite's tasks whose one-step env's policy-search env is ``task``'s
    (the same motion, searched as a BSR controller)."""
    from bsr_gym.envs import POLICY_SPECS, policy_env

    same = [highs[other.name] for other in suite.tasks
            if other.env not in POLICY_SPECS and policy_env(other.env) == task.env]
    return max(same, default=-math.inf)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("suite")
    parser.add_argument("--random", type=int, default=200, help="random evaluations per task, without references")
    args = parser.parse_args(argv)
    if args.random < 1:
        print("suite_targets: --random must be at least 1", file=sys.stderr)
        return 2
    try:
        suite = load_suite(args.suite)
    except ValueError as error:
        print(f"suite_targets: {error}", file=sys.stderr)
        return 2
    refs = references(suite.label)
    lows, highs = {}, {}
    for task in suite.tasks:
        if refs:
            random = refs["random"].curves[task.name]
            low = float(np.median([curve.best_at(task.budget) for curve in random.values()]))
            high = max(curve.best_at(task.budget) for record in refs.values() for curve in record.curves[task.name].values())
        else:
            low = optimizers.optimize(task.env, "random", budget=args.random, seed=0, workers=1,
                                      env_kwargs=task.env_kwargs).best_fitness
            high = best_shipped(task)
        lows[task.name], highs[task.name] = low, high
    for task in suite.tasks:  # a policy-search task (no controller ships for one) takes its motion's best
        high = highs[task.name] if math.isfinite(highs[task.name]) else same_motion_best(task, suite, highs)
        print(f"{task.name}: targets = {levels(lows[task.name], high)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
