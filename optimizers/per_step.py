"""SB3 agents acting at every control step of a per-step twin, with the driver's history.

:func:`optimizers.optimize` sends a twin env id (``BSR/RexWalkControl-v0``) here. The agent
(``ppo``, ``sac`` or ``td3``) learns with ``model.learn`` on ``n_envs`` twins in this process
until the budget of simulation steps is used up; every finished episode is one history row
(``fitness`` = its undiscounted return, which equals the one-step env's fitness of the same
motion), so per-step agents and one-step searches share run folders, histories and plots. The
best episode's info goes to ``best.json``; the final policy to ``policy.zip``.

Determinism: SB3's seed seeds torch, numpy and the envs, and torch runs on one thread during
learning (multi-threaded CPU kernels may sum in a different order), so a seed gives the same run.
Per-step agents do not use worker processes.

Checkpoints and resume: every ``checkpoint_every`` finished episodes the agent (``agent.zip``),
its replay buffer (off-policy agents, ``replay_buffer.pkl``) and observation statistics
(``normalize=True``: SB3's ``VecNormalize``, ``vecnormalize.pkl``) are written, each file
atomically and named by the episode count, then ``checkpoint.pkl`` (history, best, steps used)
naming them, so a kill at any moment leaves a consistent checkpoint. At every checkpoint and at
the end, the policy of the moment also acts deterministically for one episode on a twin of its
own (:func:`deterministic_return`; ``evaluations.json``): the curve of what the run would leave if
it stopped there, which does not touch the learning (no random draw, no statistics updated).
``resume=True`` loads the checkpoint and learns on for the steps left. A learner is live
mid-episode, so the episodes in flight at the checkpoint are dropped and the envs start new ones,
reseeded by the episode count: a resumed run is deterministic given its checkpoint, but it is not
bit for bit the run that was not killed.
"""
from __future__ import annotations

import copy
import os
import pickle
import time
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from bsr_gym.optimizers.result import Result
from bsr_gym.optimizers.run_folder import HISTORY_DTYPE, RunFolder, check_same_run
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
                   n_envs: int = 1, checkpoint_every: int = 500, normalize: bool = False, **hyperparameters: Any):
    """Train an SB3 agent on the twin ``env_id`` for ``steps`` simulation steps; a driver :class:`Result`.

    ``callback(model, history)`` runs after every finished episode; returning False stops.
    ``normalize``: observations and rewards through SB3's ``VecNormalize`` (as rl-baselines3-zoo's
    ``normalize: true``); its statistics are saved with the policy (``vecnormalize.pkl``).
    """
    import stable_baselines3
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from bsr_gym.envs import policy_env

    agents = sb3_agents()
    if not isinstance(optimizer, str) or optimizer not in agents:
        raise ValueError(f"a per-step twin ({env_id}) is learned by an SB3 agent; optimizer must be one of "
                         f"{sorted(agents)}, got {optimizer!r} (searches use the one-step env, or with --policy "
                         f"linear|mlp a neural policy's weights: {policy_env(env_id)})")
    if int(checkpoint_every) < 1:
        raise ValueError(f"checkpoint_every must be a positive number of episodes, got {checkpoint_every}")
    algorithm, defaults = agents[optimizer].algorithm, agents[optimizer].per_step_defaults
    settings = copy.deepcopy({**defaults, **hyperparameters})  # SB3 edits policy_kwargs in place
    shown = {"n_envs": n_envs, **({"normalize": True} if normalize else {}), **hyperparameters}
    config = {"env_id": env_id, "optimizer": optimizer, "seed": seed, "budget": None, "steps": steps,
              "hyperparameters": shown, "env_kwargs": env_kwargs or {}}
    state = None
    if resume:
        if out is None:
            raise ValueError("resume=True needs the run folder as out=")
        folder = RunFolder(out)
        check_same_run(folder.config, config)
        folder.lock()
        if folder.status().get("finished"):
            raise ValueError(f"cannot resume {out}: it learned its {steps} simulation steps (its policy: policy.zip)")
        state = folder.checkpoint() if folder.has_checkpoint else None  # none: killed before the first, start again
    else:
        folder = RunFolder.create(out, config) if out is not None else None
    logs = [EpisodeLog(gym.make(env_id, **(env_kwargs or {}))) for _ in range(int(n_envs))]
    frame_skip = logs[0].unwrapped.frame_skip
    vec_env = DummyVecEnv([lambda log=log: log for log in logs])
    if normalize:
        vec_env = VecNormalize(vec_env)
    # rows of a checkpoint from before the cpu column: cpu unknown
    rows: list[tuple] = [] if state is None else [(*row, np.nan)[:len(HISTORY_DTYPE)] for row in state["rows"]]
    evaluations: list[tuple] = [] if state is None else list(state.get("evaluations", []))  # none before they were kept
    best = {"fitness": -np.inf, "info": {}} if state is None else dict(state["best"])
    used_before = 0 if state is None else int(state["used"])
    started = time.perf_counter() - (0.0 if state is None else float(state["elapsed"]))
    # the envs are in this process (DummyVecEnv): its CPU time is the run's (unknown from a checkpoint before it)
    cpu_started = time.process_time() - (0.0 if state is None else float(state.get("cpu", np.nan)))
    if folder is not None:
        folder.rewrite_history(np.array(rows, dtype=HISTORY_DTYPE))  # drop rows written after the checkpoint
        folder.write_evaluations(evaluations)
        if state is not None and rows:
            folder.write_best(best["fitness"], None, best["info"], {"algorithm": algorithm, "policy": "policy.zip"})

    checkpointed = dict(state["files"]) if state is not None else {}  # the files of the last checkpoint

    def evaluate(model) -> None:
        """The policy now, acting deterministically for one episode (a row of evaluations.json)."""
        policy = deterministic_return(model, env_id, env_kwargs or {}, pickle.dumps(vec_env) if normalize else None)
        evaluations.append((len(rows), sum(log.steps for log in logs) + used_before, time.perf_counter() - started,
                            time.process_time() - cpu_started, policy))
        folder.write_evaluations(evaluations)

    def save_checkpoint(model) -> None:
        """The policy's evaluation, the agent's files (named by the episode count), then checkpoint.pkl naming them."""
        evaluate(model)
        tag, files = len(rows), {}
        writers = {"agent.zip": model.save}
        if getattr(model, "replay_buffer", None) is not None:  # off-policy agents
            writers["replay_buffer.pkl"] = model.save_replay_buffer
        if normalize:
            writers["vecnormalize.pkl"] = vec_env.save
        for kind, write in writers.items():
            stem, suffix = kind.split(".")
            path = folder.path / f"{stem}-{tag}.{suffix}"
            write(f"{path}.tmp")  # a suffix of its own: SB3 adds none to it
            os.replace(f"{path}.tmp", path)
            files[stem] = path.name
        folder.write_checkpoint({"done": len(rows), "rows": rows, "best": best,
                                 "used": sum(log.steps for log in logs) + used_before,
                                 "elapsed": time.perf_counter() - started, "cpu": time.process_time() - cpu_started,
                                 "files": files, "evaluations": evaluations})
        for name in checkpointed.values():  # the checkpoint before is not needed any more
            if name not in files.values():
                (folder.path / name).unlink(missing_ok=True)
        checkpointed.clear()
        checkpointed.update(files)

    class Recorder(BaseCallback):
        """Turns finished episodes into history rows, checkpoints, and stops learning when the budget is spent."""

        since_checkpoint = 0

        def _on_step(self) -> bool:
            used = sum(log.steps for log in logs) + used_before
            for log in logs:
                for episode_return, info, _ in log.finished:
                    first = len(rows)
                    improved = episode_return > best["fitness"]
                    if improved:
                        best.update(fitness=episode_return, info=info)
                    rows.append((len(rows), episode_return, best["fitness"], time.perf_counter() - started, used,
                                 time.process_time() - cpu_started))
                    self.since_checkpoint += 1
                    if folder is not None:
                        folder.append_history(np.array(rows[first:], dtype=HISTORY_DTYPE))
                        if improved:
                            folder.write_best(episode_return, None, info, {"algorithm": algorithm, "policy": "policy.zip"})
                    if callback is not None and callback(self.model, np.array(rows, dtype=HISTORY_DTYPE)) is False:
                        return False
                log.finished.clear()
            if folder is not None and self.since_checkpoint >= checkpoint_every and used < steps:
                save_checkpoint(self.model)
                self.since_checkpoint = 0
            return used < steps

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        cls = getattr(stable_baselines3, algorithm)
        if state is None:
            model = cls("MlpPolicy", vec_env, seed=seed, device="cpu", verbose=0, **settings)
        else:
            files = state["files"]
            if normalize:
                vec_env = VecNormalize.load(str(folder.path / files["vecnormalize"]), vec_env.venv)
            model = cls.load(folder.path / files["agent"], env=vec_env, device="cpu")
            if "replay_buffer" in files:
                model.load_replay_buffer(folder.path / files["replay_buffer"])
            model.set_random_seed(seed + len(rows))  # new episodes from here, the same for every resume
        left = -(-(int(steps) - used_before) // frame_skip)
        model.learn(total_timesteps=max(left, 1), callback=Recorder(), reset_num_timesteps=state is None)
        used = sum(log.steps for log in logs) + used_before
        if folder is not None:
            if not evaluations or evaluations[-1][0] != len(rows):  # the final policy, unless just evaluated
                evaluate(model)
            model.save(folder.path / "policy.zip")
            if normalize:
                vec_env.save(str(folder.path / "vecnormalize.pkl"))
            folder.write_status(done=len(rows), steps=used, retried=0, finished=used >= steps)
    finally:
        torch.set_num_threads(threads)
        vec_env.close()
        if folder is not None:
            folder.unlock()
    return Result(env_id=env_id, optimizer=optimizer, seed=seed, budget=len(rows), best_x=None,
                  best_fitness=float(best["fitness"]), best_info=best["info"], controller=model,
                  history=np.array(rows, dtype=HISTORY_DTYPE), seconds=time.perf_counter() - started,
                  hyperparameters=shown)


def deterministic_return(model, env_id: str, env_kwargs: dict, statistics: bytes | None = None) -> float:
    """The return of one episode of ``model`` acting deterministically on a twin of its own (reset
    with seed 0), seeing observations through ``statistics`` (a pickled ``VecNormalize``, as
    ``vecnormalize.pkl`` holds it, if it learned with one) frozen: the learner's envs and
    statistics are not touched."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = DummyVecEnv([lambda: EpisodeLog(gym.make(env_id, **env_kwargs))])
    log = env.envs[0]
    if statistics is not None:
        frozen = pickle.loads(statistics)  # as VecNormalize.load makes it
        frozen.set_venv(env)
        frozen.training, frozen.norm_reward = False, False  # the reward as the task gives it
        env = frozen
    env.seed(0)
    observation = env.reset()
    while not log.finished:
        action, _ = model.predict(observation, deterministic=True)
        observation, _, _, _ = env.step(action)
    env.close()
    return float(log.finished[0][0])


def policy_return(folder: str | os.PathLike) -> float:
    """The return of one episode of a per-step run's final policy (``policy.zip``, and its
    ``vecnormalize.pkl`` statistics if it learned with ``normalize=True``) acting deterministically
    on the run's twin: what the run leaves to replay (its best episode was a sample)."""
    import stable_baselines3

    folder = RunFolder(folder)
    config = folder.config
    algorithm = sb3_agents()[config["optimizer"]].algorithm
    model = getattr(stable_baselines3, algorithm).load(folder.path / "policy.zip", device="cpu")
    statistics = folder.path / "vecnormalize.pkl"
    return deterministic_return(model, config["env_id"], config.get("env_kwargs", {}),
                                statistics.read_bytes() if statistics.is_file() else None)
