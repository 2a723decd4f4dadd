"""What a plain RL agent meets on a twin's -v0 and -v1: episodes, how many diverge, how long they last.

    python benchmarks/twin_versions.py [--env BSR/RexWalkControl] [--steps 30000] [--seed 0]

SB3's PPO with its defaults (``PPO("MlpPolicy", env)``, as a user first tries it) learns each
version of the twin for ``--steps`` agent steps. v0 sets the PD targets to the actions at once;
v1 makes them follow through the BSR controllers' 50 ms lag (``command_tau=0.05``). Printed per
version: the episodes, how many ended in a diverged simulation (``info["diverged"]``), their
mean length in agent steps and the mean return of the last tenth of the episodes.
"""
from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np

import bsr_gym  # noqa: F401  (registers the envs)
from bsr_gym.cli.common import OneLineParser


class Episodes(gym.Wrapper):
    """Keeps (agent steps, diverged, return) of every finished episode."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.done: list[tuple[int, bool, float]] = []
        self._steps, self._return = 0, 0.0

    def reset(self, **kwargs):
        self._steps, self._return = 0, 0.0
        return self.env.reset(**kwargs)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._steps, self._return = self._steps + 1, self._return + float(reward)
        if terminated or truncated:
            self.done.append((self._steps, bool(info["diverged"]), self._return))
        return observation, reward, terminated, truncated, info


def main() -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="BSR/RexWalkControl", help="a twin's name without its version")
    parser.add_argument("--steps", type=int, default=30_000, help="agent steps per version")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rollout", type=int, default=2048, help="PPO's n_steps (2048, SB3's default)")
    args = parser.parse_args()
    if args.steps < 1 or args.rollout < 2:
        parser.exit(2, f"twin_versions: --steps must be 1 or more and --rollout 2 or more, got {args.steps}, {args.rollout}\n")
    ids = [f"{args.env}-v{version}" for version in (0, 1)]
    for env_id in ids:
        if env_id not in gym.registry or not bsr_gym.envs.is_twin(env_id):
            parser.exit(2, f"twin_versions: {env_id} is not a registered twin; e.g. BSR/RexWalkControl\n")
    import torch
    from stable_baselines3 import PPO

    from bsr_gym.optimizers.agents.sb3 import silent_logger

    torch.set_num_threads(1)
    print(f"PPO, SB3's defaults (n_steps {args.rollout}), {args.steps:,} agent steps, seed {args.seed}")
    print(f"{'twin':26s} {'episodes':>9s} {'diverged':>9s} {'mean length':>12s} {'last tenth: mean return':>24s}")
    for env_id in ids:
        env = Episodes(gym.make(env_id))
        model = PPO("MlpPolicy", env, seed=args.seed, n_steps=args.rollout, batch_size=min(64, args.rollout), device="cpu")
        model.set_logger(silent_logger())  # SB3's default logger makes a folder in the temp dir
        model.learn(total_timesteps=args.steps)
        lengths, diverged, returns = (np.array(column) for column in zip(*env.done)) if env.done else ([0], [0], [0])
        tail = returns[-max(1, len(returns) // 10):]
        print(f"{env_id:26s} {len(env.done):9d} {int(np.sum(diverged)):9d} {np.mean(lengths):12.1f} {np.mean(tail):24.3f}")
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
