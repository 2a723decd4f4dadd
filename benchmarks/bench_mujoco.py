"""MuJoCo beside PyBullet, one run, per figure: time per evaluation, per physics step, and the share
of an evaluation spent outside the engine's step; and time-based batches through mujoco.rollout.

    python benchmarks/bench_mujoco.py              # about a minute
    python benchmarks/bench_mujoco.py --repeat 20
    python benchmarks/bench_mujoco.py --only a1-walk laikago-walk mini-cheetah-walk

Each task plays its shipped controller (a whole episode on PyBullet; on MuJoCo it may fall
sooner, so compare the time per physics step, which does not depend on when a motion ends) and
``--repeat`` random controllers. The ratio column is PyBullet's time per step over MuJoCo's, both
from the one-step loop on one core. ``rollout`` times a batch of 16 random time-based controllers
through ``env.step_batch`` (MuJoCo's C loop, 1 and 2 threads; the results are the loop's, bit for bit).
"""
from __future__ import annotations

import time

import numpy as np

import bsr_gym  # noqa: F401
from bsr_gym import pretrained
from bsr_gym.benchmark import measure
from bsr_gym.cli.common import OneLineParser

TASKS = ("rex-walk", "cujo-bound", "rex-turn", "bob-biped-time", "bob-biped", "rex-walk-robust", "a1-walk", "laikago-walk",
         "mini-cheetah-walk")


def per_step(env, actions: np.ndarray) -> tuple[float, float, float, float]:
    """(ms per evaluation, share outside the step, us per physics step, steps per evaluation)."""
    ms, _, outside = measure(env, actions)
    steps, walls = [], []
    for a in actions:
        start = time.perf_counter()
        _, info = env.evaluate(a)
        walls.append(time.perf_counter() - start)
        steps.append(info["steps"])
    return ms, outside, 1e6 * sum(walls) / sum(steps), float(np.mean(steps))


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="random controllers per task beside the shipped one")
    parser.add_argument("--only", nargs="*", choices=TASKS, default=list(TASKS))
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"{'task':16} {'engine':9} {'ms/eval':>8} {'outside':>8} {'us/step':>8} {'steps':>6} {'ratio':>6}")
    for name in args.only:
        shipped = pretrained.load(name)
        rows = {}
        for backend in ("pybullet", "mujoco"):
            env = shipped.make(backend=backend).unwrapped
            actions = np.vstack([shipped.x, rng.uniform(-1, 1, (args.repeat, env.genome.size)) * 0.5])
            env.evaluate(actions[0])  # warm-up
            rows[backend] = per_step(env, actions)
            env.close()
        for backend, (ms, outside, us, steps) in rows.items():
            ratio = rows["pybullet"][2] / us
            print(f"{name:16} {backend:9} {ms:8.1f} {outside:8.0%} {us:8.2f} {steps:6.0f} {ratio:6.2f}")
    print("\nrollout: 16 random time-based controllers per batch (ms per evaluation; us per physics step)")
    for name in [n for n in ("rex-walk", "cujo-bound", "bob-biped-time", "a1-walk") if n in args.only]:
        shipped = pretrained.load(name)
        for threads in (1, 2):
            env = shipped.make(backend="mujoco", threads=threads).unwrapped
            batch = rng.uniform(-1, 1, (16, env.genome.size)) * 0.5
            env.evaluate_batch(batch[:2])  # warm-up
            start = time.perf_counter()
            env.evaluate_batch(batch)
            wall = time.perf_counter() - start
            start = time.perf_counter()
            steps = sum(env.evaluate(x)[1]["steps"] for x in batch)
            loop = time.perf_counter() - start
            print(f"{name:16} threads {threads}: rollout {wall / 16e-3:6.1f} ms/eval ({1e6 * wall / (16 * env.n_steps):5.2f} "
                  f"us/step, every motion to its end); the loop {loop / 16e-3:6.1f} ms/eval ({1e6 * loop / steps:5.2f} us/step, "
                  "stopping at falls)")
            env.close()


if __name__ == "__main__":
    main()
