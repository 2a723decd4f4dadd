"""What a per-step agent's learning costs beside the simulation it learns from, and what that makes a study run.

    python benchmarks/bench_agent_cost.py [--env BSR/RexWalk-v0] [--agent-steps 400] [--warm-up 1000]

SAC with the study's hyperparameters (studies/rl_vs_evolution/rl_study.py, rl-baselines3-zoo's for
AntBulletEnv-v0) on a figure's twin: it learns from ``--warm-up`` agent steps on (1,000;
``learning_starts`` lowered from the zoo's 10,000, so the timed steps train), then ``--agent-steps`` more are
timed, once with torch on one thread (the study's runs: one core each) and once on two. Beside
it, the same number of twin steps with random actions: the simulation alone. Printed: ms per
agent step (a twin step is ``frame_skip`` = 5 simulation steps, and SAC makes one gradient step
per agent step: 8 every 8), the simulation's share, and what a study run of 2,000,000
simulation steps costs at that rate. All figures come from one run: the machine is shared, so
compare the ratios, not the milliseconds across runs.
"""
from __future__ import annotations

import time

import gymnasium as gym

import bsr_gym
from bsr_gym.optimizers.agents.agent_presets import zoo_hyperparameters
from bsr_gym.cli.common import OneLineParser

STUDY_STEPS = 2_000_000


def simulation_only(twin_id: str, agent_steps: int) -> float:
    """CPU ms per twin step of random actions."""
    env = gym.make(twin_id)
    env.action_space.seed(0)
    env.reset(seed=0)
    start = time.process_time()
    for _ in range(agent_steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    env.close()
    return (time.process_time() - start) / agent_steps * 1e3


def learning(twin_id: str, agent_steps: int, threads: int, warm_up: int) -> tuple[float, float]:
    """(CPU ms, wall ms) per agent step of SAC learning on ``threads`` torch threads, after ``warm_up`` steps."""
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(threads)
    settings = dict(zoo_hyperparameters("sac"), learning_starts=warm_up)
    from bsr_gym.optimizers.agents.sb3 import silent_logger

    model = SAC("MlpPolicy", gym.make(twin_id), seed=0, device="cpu", verbose=0, **settings)
    model.set_logger(silent_logger())  # SB3's default logger makes a folder in the temp dir
    model.learn(warm_up + 8 * 2)  # the buffer's start, and two training calls (the first ones' set-up)
    cpu, wall = time.process_time(), time.perf_counter()
    model.learn(agent_steps, reset_num_timesteps=False)
    return (time.process_time() - cpu) / agent_steps * 1e3, (time.perf_counter() - wall) / agent_steps * 1e3


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="BSR/RexWalk-v0", help="a one-step env; its twin is timed")
    parser.add_argument("--agent-steps", type=int, default=400, help="agent steps timed (a multiple of 8)")
    parser.add_argument("--warm-up", type=int, default=1_000, help="agent steps learned before the timed ones")
    args = parser.parse_args()
    if args.agent_steps < 8 or args.agent_steps % 8:
        parser.exit(2, f"bench_agent_cost: --agent-steps must be a positive multiple of 8, got {args.agent_steps}\n")
    if args.warm_up < 1:
        parser.exit(2, f"bench_agent_cost: --warm-up must be 1 or more, got {args.warm_up}\n")
    try:
        twin_id = bsr_gym.control_twin(args.env)
    except Exception as error:  # an unknown env id: its message names the ids there are
        parser.exit(2, f"bench_agent_cost: {error}\n")
    frame_skip = gym.make(twin_id).unwrapped.frame_skip
    agent_steps_of_run = STUDY_STEPS // frame_skip
    simulated = simulation_only(twin_id, args.agent_steps)
    print(f"{twin_id}: {args.agent_steps} agent steps timed ({frame_skip} simulation steps each); "
          f"a study run of {STUDY_STEPS:,} simulation steps is {agent_steps_of_run:,} agent steps")
    print(f"{'':24} {'CPU ms/step':>12} {'wall ms/step':>13} {'simulation share':>17} {'run: CPU h':>11} {'run: wall h':>12}")
    print(f"{'simulation alone':24} {simulated:12.2f} {'':>13} {'':>17} {simulated * agent_steps_of_run / 3.6e6:11.2f}")
    for threads in (1, 2):
        cpu, wall = learning(twin_id, args.agent_steps, threads, args.warm_up)
        print(f"{f'SAC, {threads} torch thread(s)':24} {cpu:12.2f} {wall:13.2f} {simulated / cpu:17.1%} "
              f"{cpu * agent_steps_of_run / 3.6e6:11.2f} {wall * agent_steps_of_run / 3.6e6:12.2f}")


if __name__ == "__main__":
    main()
