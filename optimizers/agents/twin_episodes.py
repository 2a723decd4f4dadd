"""A twin's episodes as the per-step driver (optimizers/agents/per_step.py) sees them: logged step by step,
replayed on a new twin (exact resume), and played by a policy deterministically (its evaluations)."""
from __future__ import annotations

import copy
import functools
import os
import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from bsr_gym.optimizers.agents.agent_files import agent_settings, frozen_normalizer, load_weights, make_agent
from bsr_gym.optimizers.run_folder import RunFolder
from bsr_gym.optimizers.agents.sb3 import one_torch_thread, sb3_agents


class EpisodeLog(gym.Wrapper):
    """Sums each episode's rewards in float64 (SB3 keeps float32), counts simulation steps, and
    keeps what the episode in flight needs to be replayed on a new twin (:meth:`state`, :meth:`restore`).

    Every step's info gets ``episode_log``: this env's simulation steps and its process's CPU
    seconds so far, and at an episode's end its return and its info as the twin gave it (before
    the vector env adds its own keys), so the learner reads them wherever the env runs."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.steps = 0  # simulation steps taken in this env, all episodes
        self._return = self._episode_steps = 0
        self._episode: dict | None = None  # the generator's state before the reset, its arguments, the actions since

    def reset(self, **kwargs):
        generator = getattr(self.unwrapped, "_np_random", None)  # None until first seeded
        self._episode = {"generator": None if generator is None else copy.deepcopy(generator.bit_generator.state),
                         "reset": kwargs, "actions": []}
        self._return = self._episode_steps = 0
        return self.env.reset(**kwargs)

    def state(self) -> dict:
        return {"steps": self.steps, "episode": copy.deepcopy(self._episode)}

    def restore(self, state: dict) -> None:
        """Bring a new twin to where :meth:`state` was taken: the same reset, the same actions."""
        episode = state["episode"]
        if episode is not None:
            if episode["generator"] is not None:
                bit_generator = getattr(np.random, episode["generator"]["bit_generator"])()
                bit_generator.state = episode["generator"]
                self.unwrapped._np_random = np.random.Generator(bit_generator)
            self.reset(**episode["reset"])
            for action in episode["actions"]:
                self.step(action)
        self.steps = state["steps"]

    def step(self, action):
        self._episode["actions"].append(np.array(action, copy=True))
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        self.steps += info["steps"] - self._episode_steps
        self._episode_steps = info["steps"]
        log = {"steps": self.steps, "cpu": time.process_time()}
        if terminated or truncated:
            log.update(episode_return=self._return, episode_info=dict(info))
        info["episode_log"] = log
        # float32, as DummyVecEnv stores it: SubprocVecEnv would stack float64, and the agent would learn otherwise
        return observation, np.float32(reward), terminated, truncated, info


def logged_twin(env_id: str, env_kwargs: dict) -> EpisodeLog:
    """A twin in its :class:`EpisodeLog` (a module-level function: subprocesses unpickle it by name)."""
    return EpisodeLog(gym.make(env_id, **env_kwargs))


def deterministic_return(model, env_id: str, env_kwargs: dict, statistics: dict | None = None) -> float:
    """The return of one episode of ``model`` acting deterministically on a twin of its own (reset
    with seed 0), seeing observations through ``statistics`` (a ``VecNormalize``'s state, as
    ``vecnormalize.npz`` holds it, if it learned with one) frozen: the learner's envs and
    statistics are not touched. A twin that draws ``scenarios`` is judged on each of them once, in
    order: the mean of those returns (what a policy-search env's ``aggregate="mean"`` gives)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = DummyVecEnv([functools.partial(logged_twin, env_id, env_kwargs)])
    if statistics is not None:
        env = frozen_normalizer(statistics, env)  # the reward as the task gives it
    returns = []
    for scenario in env_kwargs.get("scenarios") or [None]:
        env.seed(0)
        env.set_options(None if scenario is None else {"scenario": scenario})  # for the next reset only
        observation, log = env.reset(), {}
        while "episode_return" not in log:
            action, _ = model.predict(observation, deterministic=True)
            observation, _, _, infos = env.step(action)
            log = infos[0]["episode_log"]
        returns.append(float(log["episode_return"]))
    env.close()
    return float(np.mean(returns))  # one episode: its return, exactly


@dataclass
class PolicyEpisode:
    """One episode of a per-step run's final policy acting deterministically, measured."""

    env_id: str  # the twin it acted on
    optimizer: str  # the agent that learned it
    episode_return: float  # the one-step fitness of the motion (float64 sum of the twin's rewards)
    metrics: dict[str, float]  # bsr_gym.metrics.measured: the task's terms, and footfalls, slide, drift for a figure
    frames: list[np.ndarray]  # the twin rendered at every control step (``render=True``)
    fps: int  # the twin's control rate: the frames' rate
    trajectory: object  # the motion's samples (an ArticulatedTrajectory or a MassSpringTrajectory)
    horizon: int  # physics steps the episode would last without a fall: the twin's, or the scenario's


def policy_episode(folder: str | os.PathLike, render: bool = False, scenario=None) -> PolicyEpisode:
    """The final policy of a per-step run (``policy.zip``, seeing observations through its
    ``vecnormalize.npz`` statistics, frozen, if it learned with ``normalize=True``) acting
    deterministically for one episode on a twin of the run's env and keywords, reset with seed 0 as
    its evaluations are (:func:`deterministic_return`, to the last bit: tested), its motion measured
    from the simulator's state as a controller's is (``bsr-gym replay RUN --metrics``); or from a
    ``scenario`` (the twin's ``reset`` option: ``bsr-gym robustness RUN``). A run that trained on
    ``scenarios`` plays the task's own episode here unless given one of them."""
    from bsr_gym.metrics import measured, recording_poses

    from bsr_gym.inputs import env_keywords, registered_env

    folder = RunFolder(folder)
    config = folder.config
    where = str(folder.path / "config.json")
    env_id = registered_env(config.get("env_id"), f"{where}: field 'env_id'")
    # the twin as it learned on, without its draw of scenarios: the episode is the one asked for, or the task's own
    env_kwargs = {k: v for k, v in env_keywords(config.get("env_kwargs"), env_id, where).items() if k != "scenarios"}
    twin = gym.make(env_id, render_mode="rgb_array" if render else None, **env_kwargs)
    model, normalize = final_policy(folder, twin)
    figure = recording_poses(twin)
    observation, _ = twin.reset(seed=0, options=None if scenario is None else {"scenario": scenario})
    frames, total = [twin.render()] if render else [], 0.0
    with one_torch_thread():  # as the run evaluated its policies
        while True:
            # a batch of one, as the vector env of its evaluations hands it over
            seen = observation[None] if normalize is None else normalize(observation[None])
            action, _ = model.predict(seen, deterministic=True)
            observation, reward, terminated, truncated, info = twin.step(action[0])
            total += float(reward)
            frames += [twin.render()] if render else []
            if terminated or truncated:
                break
    motion = twin.unwrapped
    trajectory = motion._trajectory()
    metrics = measured(info, figure, trajectory if figure is not None else None)
    horizon = motion.motion.n_steps  # the scenario's, if one was played
    twin.close()
    return PolicyEpisode(config["env_id"], config["optimizer"], total, metrics, frames, motion.metadata["render_fps"],
                         trajectory, horizon)


def final_policy(folder: RunFolder, twin: gym.Env):
    """A per-step run's final policy: the agent made anew as the run made it (on ``twin``'s spaces),
    with the weights of ``policy.zip``, and its observation normalization (``vecnormalize.npz``,
    frozen) or None. Nothing of the folder is unpickled (optimizers/agents/agent_files.py)."""
    import stable_baselines3
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
    from stable_baselines3.common.vec_env import DummyVecEnv

    config = folder.config
    optimizer = config["optimizer"]
    settings = agent_settings(optimizer, config.get("hyperparameters", {}))
    if issubclass(getattr(stable_baselines3, sb3_agents()[optimizer].algorithm), OffPolicyAlgorithm):
        settings["buffer_size"] = 1  # the policy acts only: no room for a replay buffer
    model = make_agent(optimizer, DummyVecEnv([lambda: twin]), 0, settings)
    load_weights(model, folder.path / "policy.zip")
    statistics = folder.path / "vecnormalize.npz"
    if (folder.path / "vecnormalize.pkl").is_file() and not statistics.is_file():
        raise ValueError(f"{folder.path / 'vecnormalize.pkl'} is a pickle, written by an older bsr-gym; bsr-gym no "
                         "longer opens pickles (one can run code when it is opened): train the run again")
    if not statistics.is_file():
        return model, None
    return model, frozen_normalizer(statistics, DummyVecEnv([lambda: twin])).normalize_obs


def policy_return(folder: str | os.PathLike) -> float:
    """The return of one episode of a per-step run's final policy acting deterministically on the
    run's twin (:func:`policy_episode`): what the run leaves to replay (its best episode was a
    sample). A run that trained on ``scenarios``: the mean over them, as its evaluations."""
    scenarios = RunFolder(folder).config.get("env_kwargs", {}).get("scenarios") or [None]
    return float(np.mean([policy_episode(folder, scenario=scenario).episode_return for scenario in scenarios]))
