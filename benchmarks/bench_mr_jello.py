"""Milliseconds per evaluation and the share of time outside stepSimulation, per env.

    python benchmarks/bench_mr_jello.py [--evaluations 30]

Prints one table measured in one run, so the ratios hold even on a noisy shared machine:
- per registered env: ms per evaluation (median, untimed loop) and, from a run with the timed
  stepper, ms inside stepSimulation and the share of wall time outside it;
- "naive" reference: the same physics with the loop a first version would write (positions and
  velocities read per body, forces accumulated with np.add.at, PyBullet's default 50 solver
  iterations), for the before/after comparison;
- solver iterations 50 versus our 10, with the jump fitness reached, to show what it costs.
"""
from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pybullet as p

import bsr_gym
from bsr_gym.envs.mr_jello import MrJelloEnv
from bsr_gym.sim.world import PhysicsConfig
from bsr_gym.benchmark import measure
from bsr_gym.cli.common import OneLineParser


def naive_evaluation(env: MrJelloEnv, action: np.ndarray) -> tuple[float, float]:
    """The straightforward loop, on the env's own body: (wall s, s inside stepSimulation)."""
    body, client = env.body, env.world.client
    commands = env.genome.decode(action).rest_length_commands(
        env.n_steps, env.world.config.time_step, env.spec_data.natural_lengths, env.spec_data.actuation_tau)
    a, b = np.array(env.spec_data.springs).T
    body.reset()
    inside = 0.0
    start = time.perf_counter()
    for k in range(env.n_steps):
        x = np.array([p.getBasePositionAndOrientation(i, physicsClientId=client)[0] for i in body.ids])
        v = np.array([p.getBaseVelocity(i, physicsClientId=client)[0] for i in body.ids])
        d = x[b] - x[a]
        length = np.linalg.norm(d, axis=1)
        unit = d / length[:, None]
        tension = body.stiffness * (length - commands[k]) + body.damping * np.einsum("ij,ij->i", v[b] - v[a], unit)
        forces = np.zeros_like(x)
        np.add.at(forces, a, tension[:, None] * unit)
        np.add.at(forces, b, -tension[:, None] * unit)
        for i, f, at in zip(body.ids, forces, x):
            p.applyExternalForce(i, -1, f.tolist(), at.tolist(), p.WORLD_FRAME, physicsClientId=client)
        t0 = time.perf_counter()
        p.stepSimulation(physicsClientId=client)
        inside += time.perf_counter() - t0
    return time.perf_counter() - start, inside


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluations", type=int, default=30)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (args.evaluations, 250))

    print(f"{'env':26s} {'ms/eval':>8s} {'ms in step':>10s} {'outside step':>13s}")
    for env_id in [e for e in bsr_gym.ENV_SPECS if e.startswith("BSR/MrJello")]:
        env = gym.make(env_id).unwrapped
        env.evaluate(actions[0])  # warm-up
        ms, step_ms, outside = measure(env, actions)
        print(f"{env_id:26s} {ms:8.1f} {step_ms:10.1f} {outside:12.0%}")
        env.close()

    naive_env = MrJelloEnv(physics=PhysicsConfig(solver_iterations=50))
    runs = [naive_evaluation(naive_env, a) for a in actions]
    wall, inside = np.median([r[0] for r in runs]), np.median([r[1] for r in runs])
    print(f"{'naive loop, 50 iterations':26s} {wall * 1e3:8.1f} {inside * 1e3:10.1f} {1 - inside / wall:12.0%}")
    naive_env.close()

    print("\nsolver iterations (jump env): ms/eval, mean |fitness change| vs 50 iterations")
    reference = None
    for iterations in (50, 20, 10, 5):
        env = MrJelloEnv(physics=PhysicsConfig(solver_iterations=iterations))
        ms, _, _ = measure(env, actions[:10])
        fitness = np.array([env.evaluate(a)[0] for a in actions[:10]])
        reference = fitness if reference is None else reference
        print(f"  {iterations:3d} iterations {ms:6.1f} ms   {np.abs(fitness - reference).mean():.4f} m")
        env.close()


if __name__ == "__main__":
    main()
