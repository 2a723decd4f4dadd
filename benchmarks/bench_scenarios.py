"""What a scenario set costs: K scenarios in one evaluation against K single evaluations of the same motions.

    python benchmarks/bench_scenarios.py [--k 8] [--repeats 3]

The same K motions (the shipped Rex walk under K training scenarios of 10 s) are simulated
twice: as one evaluation of an env with ``scenarios=`` (K plays, one fitness), and as K
evaluations of K envs that each hold one of the scenarios. Both are timed in the same run,
interleaved, warm; the ratio is the overhead of the scenario machinery (the bar: at most 1.1).
"""
from __future__ import annotations

import time

import gymnasium as gym

import bsr_gym  # noqa: F401
from bsr_gym import pretrained
from bsr_gym.robustness import training_scenarios
from bsr_gym.cli.common import OneLineParser


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--k", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--horizon", type=float, default=10.0)
    args = parser.parse_args()
    shipped = pretrained.load("rex-walk")
    scenarios = training_scenarios(args.k, seed=1, horizon=args.horizon)
    together = gym.make(shipped.env_id, scenarios=scenarios).unwrapped
    apart = [gym.make(shipped.env_id, scenarios=[s]).unwrapped for s in scenarios]
    together.evaluate(shipped.x), [env.evaluate(shipped.x) for env in apart]  # warm-up
    set_seconds, single_seconds = 0.0, 0.0
    for _ in range(args.repeats):
        start = time.perf_counter()
        fitness, info = together.evaluate(shipped.x)
        set_seconds += time.perf_counter() - start
        start = time.perf_counter()
        singles = [env.evaluate(shipped.x)[0] for env in apart]
        single_seconds += time.perf_counter() - start
    assert list(info["scenarios"]["fitness"]) == singles  # the same motions
    steps = int(info["steps"])
    print(f"{args.k} scenarios of {args.horizon:g} s ({steps} physics steps in all), {args.repeats} repeats:")
    print(f"  one evaluation with the set: {set_seconds / args.repeats * 1e3:8.1f} ms")
    print(f"  {args.k} single evaluations:     {single_seconds / args.repeats * 1e3:8.1f} ms")
    print(f"  ratio set / singles: {set_seconds / single_seconds:.3f} (bar 1.1)")


if __name__ == "__main__":
    main()
