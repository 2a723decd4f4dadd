"""Milliseconds per evaluation of the articulated envs, and the options behind our choices.

    python benchmarks/bench_articulated.py [--evaluations 10]

One run prints, for full 1000-step evaluations (controllers that keep the figure up: the rest
pose plus small random offsets, checked to run all 1000 steps):
- per env: ms per evaluation, ms inside stepSimulation, share of wall time outside it;
- Rex under alternatives: PyBullet's default 50 solver iterations; POSITION_CONTROL motors
  (the joint targets solved as constraints inside stepSimulation) instead of our PD torques;
  and a 1/120 s time step (500 steps for the same 4.2 s).
"""
from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pybullet as p

import bsr_gym  # noqa: F401
from bsr_gym.envs.articulated import ArticulatedEnv
from bsr_gym.sim.world import PhysicsConfig
from bsr_gym.benchmark import measure
from bsr_gym.cli.common import OneLineParser

ENVS = ["BSR/CujoBound-v0", "BSR/RexWalk-v0", "BSR/RexTurn-v0", "BSR/BobBiped-v0"]


def upright_controllers(env, n: int, rng: np.random.Generator) -> np.ndarray:
    """Rest-pose controllers with small random offsets that run all steps without a fall.

    Bob cannot stand on point feet, so for him (after 20 tries per controller asked for) falling
    ones are kept too and the table says how many steps his evaluations lasted.
    """
    rest = env.genome.holding()
    found, fallen = [], []
    for _ in range(20 * n):
        candidate = np.clip(rest + rng.uniform(-0.15, 0.15, rest.size), -1, 1)
        (found if env.evaluate(candidate)[1]["steps"] == env.n_steps else fallen).append(candidate)
        if len(found) == n:
            break
    return np.array((found + fallen)[:n])


def position_control_ms(env: ArticulatedEnv, actions: np.ndarray) -> tuple[float, float]:
    """The same motions with PyBullet's POSITION_CONTROL motors: (ms per evaluation, ms in step)."""
    body, c = env.body, env.world.client
    walls, insides = [], []
    for a in actions:
        commands = env.genome.decode(a).angle_commands(env.n_steps, env.world.config.time_step, env.start_state.command)
        body.set_state(env.start_state)
        inside = 0.0
        start = time.perf_counter()
        for k in range(env.n_steps):
            p.setJointMotorControlArray(body.id, body.joints, p.POSITION_CONTROL, targetPositions=commands[k].tolist(),
                                        forces=body.max_torque.tolist(), physicsClientId=c)
            t0 = time.perf_counter()
            p.stepSimulation(physicsClientId=c)
            inside += time.perf_counter() - t0
        walls.append(time.perf_counter() - start)
        insides.append(inside)
    p.setJointMotorControlArray(body.id, body.joints, p.VELOCITY_CONTROL, forces=[0.0] * len(body.joints), physicsClientId=c)
    return float(np.median(walls) * 1e3), float(np.median(insides) * 1e3)


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluations", type=int, default=10)
    args = parser.parse_args()
    rng = np.random.default_rng(0)

    print(f"{'env, time-based (1000 steps, 1/240 s)':34s} {'ms/eval':>8s} {'ms in step':>10s} {'outside step':>13s}")
    for env_id in ENVS:
        env = gym.make(env_id, controller="time").unwrapped  # benchmarks/bench_sensor.py: the sensor one
        actions = upright_controllers(env, args.evaluations, rng)
        ms, step_ms, outside = measure(env, actions)
        steps = np.mean([env.evaluate(a)[1]["steps"] for a in actions])
        print(f"{env_id:34s} {ms:8.1f} {step_ms:10.1f} {outside:12.0%}   ({steps:.0f} steps on average)")
        env.close()

    rex = ArticulatedEnv("rex", "walk")
    actions = upright_controllers(rex, args.evaluations, rng)
    ms, step_ms, outside = measure(rex, actions)
    print(f"\nRex walk options{'':18s} {'ms/eval':>8s} {'ms in step':>10s} {'outside step':>13s}")
    print(f"{'PD torques, 10 iterations (ours)':34s} {ms:8.1f} {step_ms:10.1f} {outside:12.0%}")
    wall, inside = position_control_ms(rex, actions)
    print(f"{'POSITION_CONTROL motors':34s} {wall:8.1f} {inside:10.1f} {1 - inside / wall:12.0%}")
    rex.close()
    for label, physics, steps in (("PD torques, 50 iterations", PhysicsConfig(solver_iterations=50), 1000),
                                  ("PD torques, 1/120 s x 500 steps", PhysicsConfig(time_step=1 / 120), 500)):
        env = ArticulatedEnv("rex", "walk", physics=physics, n_steps=steps)
        ms, step_ms, outside = measure(env, actions)
        print(f"{label:34s} {ms:8.1f} {step_ms:10.1f} {outside:12.0%}")
        env.close()


if __name__ == "__main__":
    main()
