"""Train a Stable-Baselines3 agent on a per-step twin, then score its policy as a controller.

    python examples/04_sb3_on_a_twin.py [--steps 30000]

Every env has a per-step twin in the Gymnasium locomotion shape: observe the senses, set the
joint targets at 48 Hz, reward = the increase of the one-step env's fitness, so an episode's
return is the fitness of that motion. At ``-v1`` the joints follow the actions through the BSR
controllers' own 50 ms lag (at ``-v0`` they jump to them, and an agent's first random actions
throw Rex about: with PPO's defaults nearly every episode diverges). Any SB3 agent learns on it
as on any Gymnasium env.
"""
import argparse

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger

import bsr_gym  # noqa: F401  (registers the BSR/* ids)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30_000, help="agent steps to learn for")
    args = parser.parse_args()
    if args.steps < 1:
        parser.error(f"--steps must be at least 1, got {args.steps}")

    env = gym.make("BSR/RexWalkControl-v1")
    print("observation:", env.observation_space.shape, "action:", env.action_space.shape)
    n_steps = min(2048, args.steps)  # PPO's rollout: its default, unless the run is shorter
    model = PPO("MlpPolicy", env, seed=0, n_steps=n_steps, batch_size=min(64, n_steps), device="cpu", verbose=0)
    model.set_logger(Logger(folder=None, output_formats=[]))  # SB3's default makes a folder in the temp dir
    model.learn(total_timesteps=args.steps)

    # the policy's motion, deterministically, from the twin's nominal start
    observation, _ = env.reset(seed=0)
    episode_return, done = 0.0, False
    while not done:
        action, _ = model.predict(observation, deterministic=True)
        observation, reward, terminated, truncated, info = env.step(action)
        episode_return += reward
        done = terminated or truncated
    print(f"after {args.steps:,} agent steps: return {episode_return:.3f} (the walk's fitness of this motion)")
    env.close()


if __name__ == "__main__":
    main()
