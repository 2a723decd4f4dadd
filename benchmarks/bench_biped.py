"""What Bob's step bonus costs: his feet sampled in the simulation loop, beside the same motion untracked.

    python benchmarks/bench_biped.py [--evaluations 10]

The shipped ``bob-biped`` controller is evaluated with the default task (feet sampled every 10
physics steps for ``forward_steps``) and with ``task_options={"step_bonus": 0.0}``, which tracks
nothing. The physics and the motion are the same (the fitness differs), so the difference in
time per evaluation is the cost of the tracking and the step count.
"""
from __future__ import annotations


import numpy as np

from bsr_gym import pretrained
from bsr_gym.benchmark import measure
from bsr_gym.envs.articulated import ArticulatedEnv
from bsr_gym.cli.common import OneLineParser


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluations", type=int, default=10)
    args = parser.parse_args()
    shipped = pretrained.load("bob-biped")
    actions = np.tile(shipped.x, (args.evaluations, 1))
    rows = []
    for label, options in (("untracked", {"step_bonus": 0.0}), ("feet tracked", None)):
        env = ArticulatedEnv("bob", "biped_walk", controller="sensor", task_options=options)
        steps = env.evaluate(shipped.x)[1]["steps"]  # also the warm-up
        rows.append((label, steps, *measure(env, actions)))
        env.close()
    print(f"{'Bob':14s} {'steps':>5s} {'ms/eval':>8s} {'ms in step':>10s} {'outside':>8s}  ratio")
    for label, steps, ms, step_ms, outside in rows:
        print(f"{label:14s} {steps:5.0f} {ms:8.1f} {step_ms:10.1f} {outside:7.0%}  {ms / rows[0][2]:.2f}x")


if __name__ == "__main__":
    main()
