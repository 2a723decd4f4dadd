"""SB3 agents acting at every control step of a per-step twin, with the driver's history.

:func:`optimizers.optimize` sends a twin env id (``BSR/RexWalkControl-v0``) here. The agent
(``ppo``, ``sac`` or ``td3``) learns with ``model.learn`` on ``n_envs`` twins in this process
until the budget of simulation steps is used up; every finished episode is one history row
(``fitness`` = its undiscounted return, which equals the one-step env's fitness of the same
motion), so per-step agents and one-step searches share run folders, histories and plots. The
best episode's info goes to ``best.json``; the final policy to ``policy.zip``.

Determinism: SB3's seed seeds torch, numpy and the envs, and torch runs on one thread during
learning (multi-threaded CPU kernels may sum in a different order), so a seed gives the same run.
Per-step agents do not use worker processes and cannot resume (a live learner mid-rollout).
"""
from __future__ import annotations

import copy
import os
import time
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from bsr_gym.optimizers.result import Result
from bsr_gym.optimizers.run_folder import HISTORY_DTYPE, RunFolder
from bsr_gym.optimizers.sb3 import sb3_agents

class EpisodeLog(gym.Wrapper):
    """Sums each episode's rewards in float64 (SB3 keeps float32) and counts simulation steps."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.finished: list[tuple[float, dict, int]] = []  # (return, last info, steps so far in this env)
        self.steps = 0  # simulation steps taken in this env, all episodes
        self._return = self._episode_steps = 0

    def reset(self, **kwargs):
        self._return = self._episode_steps = 0
        return self.env.reset(**kwargs)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        self.steps += info["steps"] - self._episode_steps
        self._episode_steps = info["steps"]
        if terminated or truncated:
            self.finished.append((self._return, info, self.steps))
        return observation, reward, terminated, truncated, info


def learn_per_step(env_id: str, optimizer: str, steps: int, seed: int = 0, callback: Callable | None = None,
                   env_kwargs: dict | None = None, out: str | os.PathLike | None = None, resume: bool = False,
                   n_envs: int = 1, **hyperparameters: Any):
    """Train an SB3 agent on the twin ``env_id`` for ``steps`` simulation steps; a driver :class:`Result`.

    ``callback(model, history)`` runs after every finished episode; returning False stops.
    """
    import stable_baselines3
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    from bsr_gym.envs import policy_env

    agents = sb3_agents()
    if not isinstance(optimizer, str) or optimizer not in agents:
        raise ValueError(f"a per-step twin ({env_id}) is learned by an SB3 agent; optimizer must be one of "
                         f"{sorted(agents)}, got {optimizer!r} (searches use the one-step env, or with --policy "
                         f"linear|mlp a neural policy's weights: {policy_env(env_id)})")
    if resume:
        raise ValueError("per-step agents cannot resume (the learner is live mid-rollout); start the run again")
    algorithm, defaults = agents[optimizer].algorithm, agents[optimizer].per_step_defaults
    settings = copy.deepcopy({**defaults, **hyperparameters})  # SB3 edits policy_kwargs in place
    config = {"env_id": env_id, "optimizer": optimizer, "seed": seed, "budget": None, "steps": steps,
              "hyperparameters": {"n_envs": n_envs, **hyperparameters}, "env_kwargs": env_kwargs or {}}
    folder = RunFolder.create(out, config) if out is not None else None
    logs = [EpisodeLog(gym.make(env_id, **(env_kwargs or {}))) for _ in range(int(n_envs))]
    frame_skip = logs[0].unwrapped.frame_skip
    vec_env = DummyVecEnv([lambda log=log: log for log in logs])
    rows: list[tuple] = []
    best = {"fitness": -np.inf, "info": {}}
    started = time.perf_counter()

    class Recorder(BaseCallback):
        """Turns finished episodes into history rows; stops learning when the budget is spent."""

        def _on_step(self) -> bool:
            used = sum(log.steps for log in logs)
            for log in logs:
                for episode_return, info, _ in log.finished:
                    first = len(rows)
                    improved = episode_return > best["fitness"]
                    if improved:
                        best.update(fitness=episode_return, info=info)
                    rows.append((len(rows), episode_return, best["fitness"], time.perf_counter() - started, used))
                    if folder is not None:
                        folder.append_history(np.array(rows[first:], dtype=HISTORY_DTYPE))
                        if improved:
                            folder.write_best(episode_return, None, info, {"algorithm": algorithm, "policy": "policy.zip"})
                    if callback is not None and callback(self.model, np.array(rows, dtype=HISTORY_DTYPE)) is False:
                        return False
                log.finished.clear()
            return used < steps

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model = getattr(stable_baselines3, algorithm)("MlpPolicy", vec_env, seed=seed, device="cpu", verbose=0, **settings)
        model.learn(total_timesteps=-(-int(steps) // frame_skip), callback=Recorder())
    finally:
        torch.set_num_threads(threads)
        vec_env.close()
    used = sum(log.steps for log in logs)
    if folder is not None:
        model.save(folder.path / "policy.zip")
        folder.write_status(done=len(rows), steps=used, retried=0, finished=used >= steps)
    return Result(env_id=env_id, optimizer=optimizer, seed=seed, budget=len(rows), best_x=None,
                  best_fitness=float(best["fitness"]), best_info=best["info"], controller=model,
                  history=np.array(rows, dtype=HISTORY_DTYPE), seconds=time.perf_counter() - started,
                  hyperparameters={"n_envs": n_envs, **hyperparameters})
