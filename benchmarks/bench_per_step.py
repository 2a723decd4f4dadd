"""Cost of a per-step twin episode beside a one-step evaluation of the same motion.

    python benchmarks/bench_per_step.py [--episodes 5]

Each figure holds its rest pose (Mr. Jello his natural lengths) for a whole episode, once as
one one-step evaluation and once as a twin episode of constant actions, so the physics is the
same and the difference is the twin's own work per control step: reading and normalizing the
senses for the observation, scoring the motion so far for the reward, Gymnasium's checks.
Printed: ms per episode, the ratio twin / one-step, and the share of the twin's time spent
outside stepSimulation, at the default 48 Hz (frame_skip 5) and at 240 Hz (frame_skip 1).
"""
from __future__ import annotations

import statistics
import time

import gymnasium as gym
import numpy as np

import bsr_gym  # noqa: F401
from bsr_gym.benchmark import measure
from bsr_gym.controllers.genome import to_unit
from bsr_gym.cli.common import OneLineParser


def twin_episode(env, action) -> None:
    env.reset(seed=0)
    while True:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            return


def time_twin(twin_id: str, frame_skip: int, action_of, episodes: int) -> tuple[float, float]:
    """(median ms per episode, share outside stepSimulation)."""
    env = gym.make(twin_id, frame_skip=frame_skip)
    twin = env.unwrapped
    action = action_of(twin).astype(np.float32)
    twin_episode(env, action)  # warm-up
    walls = []
    for _ in range(episodes):
        start = time.perf_counter()
        twin_episode(env, action)
        walls.append(time.perf_counter() - start)
    twin.timed, world = True, twin.motion_env.world
    world.step_seconds = 0.0
    start = time.perf_counter()
    for _ in range(episodes):
        twin_episode(env, action)
    outside = 1 - world.step_seconds / (time.perf_counter() - start)
    env.close()
    return statistics.median(walls) * 1e3, outside


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5)
    args = parser.parse_args()
    if args.episodes < 1:
        parser.exit(2, f"bench_per_step: --episodes must be 1 or more, got {args.episodes}\n")
    hold_rods = (lambda one: one.genome.holding(), lambda twin: to_unit(np.zeros(twin.low.size), twin.low, twin.high))
    hold_cube = (lambda one: np.tile(np.r_[0.0, np.zeros(24)], one.genome.n_rules), lambda twin: np.zeros(twin.low.size))
    # Rex and Mr. Jello's jump are the study's; Cujo another figure; the tumble a task whose
    # reward needs the cube's rotation every frame (a Kabsch fit of the new frames each step)
    cases = {"BSR/RexWalk-v0": hold_rods, "BSR/CujoBound-v0": hold_rods,
             "BSR/MrJelloJump-v0": hold_cube, "BSR/MrJelloTumble-v0": hold_cube}
    print(f"{'env':22s} {'one-step ms':>11s} {'twin':>6s} {'ms':>8s} {'ratio':>6s} {'outside':>8s}")
    for env_id, (vector_of, action_of) in cases.items():
        one = gym.make(env_id).unwrapped
        vector = vector_of(one)
        one.evaluate(vector)
        one_ms, _, one_outside = measure(one, np.tile(vector, (args.episodes, 1)))
        one.close()
        print(f"{env_id:22s} {one_ms:11.1f} {'':6s} {'':8s} {'':6s} {one_outside:8.0%}")
        for frame_skip in (5, 1):
            ms, outside = time_twin(bsr_gym.control_twin(env_id), frame_skip, action_of, args.episodes)
            print(f"{'':22s} {'':11s} {f'{240 // frame_skip} Hz':>6s} {ms:8.1f} {ms / one_ms:5.2f}x {outside:8.0%}")


if __name__ == "__main__":
    main()
