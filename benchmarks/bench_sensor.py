"""Per-step cost of the sensor BSR controller beside the time-based one, same figure, same motion.

    python benchmarks/bench_sensor.py [--evaluations 5]

For a fair split the two controllers make the figure do the same thing: hold the rest pose for
the whole episode (time-based: every rule holds it; sensor: no stimulus ever fires, so the
default keeps the start pose). The physics is then identical and the difference is the
controller's own cost: reading the senses, filtering, arbitration. Bob cannot stand, so his
figures are per simulated step of falling motions of both kinds.
"""
from __future__ import annotations


import numpy as np

from bsr_gym.benchmark import measure
from bsr_gym.controllers.sensor_bsr import SensorBSR, SensorRule
from bsr_gym.envs.articulated import ArticulatedEnv
from bsr_gym.cli.common import OneLineParser


def never_firing(env) -> np.ndarray:
    n = env.genome.n_senses
    rule = SensorRule((1.0,) * n, (1.0,) * n, (0.0,) * len(env.genome.limits))
    return env.genome.encode(SensorBSR((rule,) * env.genome.n_rules))


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluations", type=int, default=5)
    args = parser.parse_args()
    print(f"{'figure':8s} {'controller':10s} {'ms/eval':>8s} {'ms/step':>8s} {'ms in step':>10s} {'outside':>8s}  ratio")
    for character, task in (("rex", "walk"), ("cujo", "bound"), ("bob", "biped_walk")):
        rows = []
        for kind in ("time", "sensor"):
            env = ArticulatedEnv(character, task, controller=kind)
            vector = env.genome.holding() if kind == "time" else never_firing(env)
            actions = np.tile(vector, (args.evaluations, 1))
            ms, step_ms, outside = measure(env, actions)
            steps = env.evaluate(vector)[1]["steps"]
            rows.append((kind, ms, ms / steps, step_ms, outside))
            env.close()
        for kind, ms, per_step, step_ms, outside in rows:
            ratio = per_step / rows[0][2]
            print(f"{character:8s} {kind:10s} {ms:8.1f} {per_step:8.3f} {step_ms:10.1f} {outside:7.0%}  {ratio:.2f}x")


if __name__ == "__main__":
    main()
