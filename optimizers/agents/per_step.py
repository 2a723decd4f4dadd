"""SB3 agents acting at every control step of a per-step twin, with the driver's history.

:func:`optimizers.optimize` sends a twin env id (``BSR/RexWalkControl-v0``) here. The agent
(``ppo``, ``sac`` or ``td3``) learns with ``model.learn`` on ``n_envs`` twins in this process
until the budget of simulation steps is used up; every finished episode is one history row
(``fitness`` = its undiscounted return, which equals the one-step env's fitness of the same
motion), so per-step agents and one-step searches share run folders, histories and plots. The
best episode's info goes to ``best.json``; the final policy to ``policy.zip`` (and its
observation statistics, ``normalize=True``, to ``vecnormalize.npz``).

Determinism: SB3's seed seeds torch, numpy and the envs, and torch runs on one thread during
learning (multi-threaded CPU kernels may sum in a different order), so a seed gives the same run.
Per-step agents do not use worker processes.

Each twin is wrapped in :class:`~bsr_gym.optimizers.agents.twin_episodes.EpisodeLog` (optimizers/agents/twin_episodes.py),
which logs its episodes and replays the one in flight on resume.

Evaluations: every ``checkpoint_every`` finished episodes, and at the end, the policy of the
moment acts deterministically for one episode on a twin of its own (:func:`deterministic_return`;
``evaluations.json``): the curve of what the run would leave if it stopped there, which does not
touch the learning (no random draw, no statistics updated).

Checkpoints and exact resume: after each evaluation, at the start of the next rollout (between
two of SB3's updates, where no rollout is half collected), the learner is checkpointed: the agent
(``agent.zip``: SB3's zip, of which only the weights are read back), its replay buffer (off-policy
agents, ``replay_buffer.npz``) and observation statistics (``normalize=True``: SB3's
``VecNormalize``, ``vecnormalize.npz``), each file atomically and named by the episode count, then
``checkpoint.npz`` naming them, with the history, the agent's state beside its weights (step
counts, last observation), the random states (torch, numpy, python, the action space's) and, per
env, how its episode in flight began (its generator's state, the reset's arguments) and its
actions since. Every file is data, never a pickle (optimizers/agents/agent_files.py). A kill at any
moment leaves a consistent checkpoint. ``resume=True`` makes the agent anew from the run's
configuration, loads the weights and the state into it, replays the episodes in flight on new
twins (the physics is deterministic) and learns on: a killed and resumed run is the run that was
not killed, bit for bit (tested with SIGKILL: PPO with ``VecNormalize``, SAC with gSDE, TD3;
PyBullet and MuJoCo).
"""
from __future__ import annotations

import functools
import os
import random
import time
from typing import Any, Callable, Iterable

import numpy as np

from bsr_gym.optimizers import saved_state
from bsr_gym.optimizers.agents import agent_files
from bsr_gym.optimizers.result import Result
from bsr_gym.optimizers.run_folder import HISTORY_DTYPE, RunFolder, check_same_run
from bsr_gym.optimizers.agents.sb3 import one_torch_thread, sb3_agents, silent_logger
from bsr_gym.optimizers.agents.twin_episodes import deterministic_return, logged_twin

CHECKPOINT_FILES = ("agent.zip", "replay_buffer.npz", "vecnormalize.npz")  # each named by the episode count
VEC_ENVS = ("dummy", "subproc")  # SB3's DummyVecEnv (the twins in this process) or SubprocVecEnv (one process each)


def learn_per_step(env_id: str, optimizer: str, steps: int, seed: int = 0, callback: Callable | None = None,
                   env_kwargs: dict | None = None, out: str | os.PathLike | None = None, resume: bool = False,
                   n_envs: int = 1, checkpoint_every: int = 500, normalize: bool = False, vec_env: str = "dummy",
                   **hyperparameters: Any):
    """Train an SB3 agent on the twin ``env_id`` for ``steps`` simulation steps; a driver :class:`Result`.

    ``callback(model, history)`` runs after every finished episode; returning False stops.
    ``normalize``: observations and rewards through SB3's ``VecNormalize`` (as rl-baselines3-zoo's
    ``normalize: true``); its statistics are saved with the policy (``vecnormalize.npz``).
    ``vec_env``: ``"dummy"`` runs the ``n_envs`` twins in this process, ``"subproc"`` each in a
    process of its own (SB3's ``SubprocVecEnv``, as rl-baselines3-zoo's ``--vec-env subproc``), so
    stepping them uses more cores; the run is the same, bit for bit, and its CPU time counts theirs.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from bsr_gym.envs import policy_env

    agents = sb3_agents()
    if not isinstance(optimizer, str) or optimizer not in agents:
        raise ValueError(f"a per-step twin ({env_id}) is learned by an SB3 agent; optimizer must be one of "
                         f"{sorted(agents)}, got {optimizer!r} (searches use the one-step env, or with --policy "
                         f"linear|mlp a neural policy's weights: {policy_env(env_id)})")
    if int(checkpoint_every) < 1:
        raise ValueError(f"checkpoint_every must be a positive number of episodes, got {checkpoint_every}")
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {list(VEC_ENVS)}, got {vec_env!r}")
    settings = agent_files.agent_settings(optimizer, hyperparameters)
    shown = {"n_envs": n_envs, **({"normalize": True} if normalize else {}),
             **({"vec_env": vec_env} if vec_env != "dummy" else {}), **hyperparameters}
    config = {"env_id": env_id, "optimizer": optimizer, "seed": seed, "budget": None, "steps": steps,
              "hyperparameters": shown, "env_kwargs": env_kwargs or {}}
    if resume:
        folder, state = _open_folder(out, config, steps)
    else:
        folder, state = (RunFolder.create(out, config) if out is not None else None), None
    twins = None
    try:  # from here on the folder is freed and the twins closed, whatever happens
        make = functools.partial(logged_twin, env_id, env_kwargs or {})
        twins = (SubprocVecEnv if vec_env == "subproc" else DummyVecEnv)([make] * int(n_envs))
        run = PerStepRun(env_id, env_kwargs or {}, steps, twins, folder, state, optimizer=optimizer,
                         normalize=normalize, checkpoint_every=int(checkpoint_every), callback=callback)
        with one_torch_thread():
            model = run.learn(settings, seed)
    finally:
        if twins is not None:
            twins.close()
        if folder is not None:
            folder.unlock()
    return Result(env_id=env_id, optimizer=optimizer, seed=seed, budget=len(run.rows), best_x=None,
                  best_fitness=float(run.best["fitness"]), best_info=run.best["info"], controller=model,
                  history=np.array(run.rows, dtype=HISTORY_DTYPE), seconds=time.perf_counter() - run.started,
                  hyperparameters=shown)


def _open_folder(out: str | os.PathLike | None, config: dict, steps: int) -> tuple[RunFolder, dict | None]:
    """The run folder to resume, locked, and its checkpoint (None: killed before the first, start again)."""
    if out is None:
        raise ValueError("resume=True needs the run folder as out=")
    folder = RunFolder(out)
    check_same_run(folder.config, config)
    folder.lock()
    try:
        if folder.status().get("finished"):
            raise ValueError(f"cannot resume {out}: it learned its {steps} simulation steps "
                             "(its policy: policy.zip)")
        state = folder.checkpoint() if folder.has_checkpoint else None
        if state is not None and "learner" not in state:
            raise ValueError(f"cannot resume {out}: its checkpoint was written by an older bsr-gym, which could "
                             "not resume an agent exactly; start the run again in a new folder")
    except BaseException:
        folder.unlock()  # the folder is free again for whatever the caller does next
        raise
    return folder, state


class PerStepRun:
    """One per-step run in progress: its twins' simulation steps, the history, evaluations and best
    episode it writes, and its checkpoints (what they hold: the module's docstring).

    ``state``: the checkpoint to go on from (its episodes in flight are replayed on ``twins`` here),
    or None for a new run. ``folder`` None: nothing is written (no evaluations, no checkpoints)."""

    def __init__(self, env_id: str, env_kwargs: dict, steps: int, twins, folder: RunFolder | None,
                 state: dict | None, optimizer: str, normalize: bool, checkpoint_every: int,
                 callback: Callable | None) -> None:
        from stable_baselines3.common.vec_env import SubprocVecEnv

        self.env_id, self.env_kwargs, self.steps, self.twins, self.folder = env_id, env_kwargs, steps, twins, folder
        self.optimizer, self.normalize, self.checkpoint_every, self.callback = (optimizer, normalize,
                                                                               checkpoint_every, callback)
        self.algorithm = sb3_agents()[optimizer].algorithm
        self.in_subprocesses = isinstance(twins, SubprocVecEnv)
        self.learner = None if state is None else state["learner"]
        saved_envs = [] if self.learner is None else self.learner["envs"]
        for k, saved in enumerate(saved_envs):
            twins.env_method("restore", saved, indices=[k])  # the episodes in flight, replayed
        # each twin's simulation steps and (in subprocesses) its process's CPU seconds, as its last info said
        self.env_steps = [saved["steps"] for saved in saved_envs] or [0] * twins.num_envs
        self.env_cpu = [0.0] * twins.num_envs
        self.rows: list[tuple] = [] if state is None else list(state["rows"])
        self.evaluations: list[tuple] = [] if state is None else list(state["evaluations"])
        self.best = {"fitness": -np.inf, "info": {}} if state is None else dict(state["best"])
        self.started = time.perf_counter() - (0.0 if state is None else float(state["elapsed"]))
        self.cpu_started = time.process_time() - (0.0 if state is None else float(state["cpu"]))
        # SB3's steps: every agent step is frame_skip simulation steps, or fewer where an episode ends
        frame_skip = twins.get_attr("frame_skip", indices=[0])[0]
        self.total = max(-(-int(steps) // frame_skip), 1) if self.learner is None else self.learner["total"]
        self.checkpointed = {} if state is None else dict(state["files"])  # the files of the last checkpoint
        self.since_evaluation = 0 if self.learner is None else self.learner["since_evaluation"]
        self.checkpoint_due = False  # an evaluation since the last checkpoint: one at the next rollout
        self.agent_env = None  # what the agent steps: the twins, or VecNormalize over them
        self.model = None
        if folder is not None:
            self._write_back_to_the_checkpoint(resumed=state is not None)

    def _write_back_to_the_checkpoint(self, resumed: bool) -> None:
        """The folder as the checkpoint left it: rows written after it dropped, files of no checkpoint removed."""
        folder = self.folder
        folder.rewrite_history(np.array(self.rows, dtype=HISTORY_DTYPE))
        folder.write_evaluations(self.evaluations)
        if resumed and self.rows:
            folder.write_best(self.best["fitness"], None, self.best["info"], self._how_to_replay)
        # a kill mid-write, or before the checkpoint before was removed, leaves files of no checkpoint
        for kind in CHECKPOINT_FILES:
            stem, suffix = kind.split(".")
            for path in folder.path.glob(f"{stem}-*.{suffix}*"):
                if path.name not in self.checkpointed.values():
                    path.unlink()

    @property
    def _how_to_replay(self) -> dict:
        """What best.json gives as the controller: the agent's final policy."""
        return {"algorithm": self.algorithm, "policy": "policy.zip"}

    def used(self) -> int:
        """Simulation steps taken, in every twin."""
        return sum(self.env_steps)

    def cpu(self) -> float:
        """The run's CPU seconds: this process's, and the twins' processes' if they have their own."""
        return time.process_time() - self.cpu_started + (sum(self.env_cpu) if self.in_subprocesses else 0.0)

    def learn(self, settings: dict, seed: int):
        """The agent, new or from the checkpoint, learning until the budget is spent; it is returned."""
        import stable_baselines3
        import torch
        from stable_baselines3.common.vec_env import VecNormalize

        agent_class = _checkpointing(getattr(stable_baselines3, self.algorithm), self)
        learner, path = self.learner, self.folder.path if self.folder is not None else None
        self.agent_env = VecNormalize(self.twins) if self.normalize else self.twins
        if learner is not None:  # statistics before the agent: its constructor reads the env's spaces only
            files = self.checkpointed
            if self.normalize:
                agent_files.restore(self.agent_env, path / files["vecnormalize"])
        model = agent_files.make_agent(self.optimizer, self.agent_env, seed, settings, agent_class)
        if learner is not None:  # made as the run made it, then brought to the checkpoint from data alone
            agent_files.load_weights(model, path / files["agent"])
            saved_state.restore(model, learner["agent"])
            if "replay_buffer" in files:
                agent_files.restore(model.replay_buffer, path / files["replay_buffer"])
            randomness = learner["random"]  # making the agent reseeded them
            torch.set_rng_state(torch.from_numpy(np.asarray(randomness["torch"], np.uint8)))
            np.random.set_state(randomness["numpy"])
            random.setstate(randomness["python"])
            model.action_space.np_random.bit_generator.state = randomness["action_space"]
        model.set_logger(silent_logger())
        self.model = model
        # learn() adds the steps already taken back to this: the same total, so the same schedules
        model.learn(total_timesteps=self.total - model.num_timesteps, callback=self.on_step,
                    reset_num_timesteps=learner is None)
        if self.folder is not None:
            self._finish(model)
        return model

    def on_step(self, _locals: dict, _globals: dict) -> bool:
        """SB3's callback after every agent step: finished episodes become history rows, an evaluation
        when due; False stops learning (the budget is spent, or ``callback`` said so)."""
        logs = [info["episode_log"] for info in _locals["infos"]]
        for k, log in enumerate(logs):
            self.env_steps[k], self.env_cpu[k] = log["steps"], log["cpu"]
        spent = self.used()
        for log in logs:
            if "episode_return" in log and not self._record(log["episode_return"], log["episode_info"], spent):
                return False
        if self.folder is not None and self.since_evaluation >= self.checkpoint_every and spent < self.steps:
            self._evaluate()
            self.since_evaluation, self.checkpoint_due = 0, True
        return spent < self.steps

    def _record(self, episode_return: float, info: dict, spent: int) -> bool:
        """A finished episode as a history row; whether to go on (``callback``'s say)."""
        improved = episode_return > self.best["fitness"]
        if improved:
            self.best.update(fitness=episode_return, info=info)
        self.rows.append((len(self.rows), episode_return, self.best["fitness"], time.perf_counter() - self.started,
                          spent, self.cpu()))
        self.since_evaluation += 1
        if self.folder is not None:
            self.folder.append_history(np.array(self.rows[-1:], dtype=HISTORY_DTYPE))
            if improved:
                self.folder.write_best(episode_return, None, info, self._how_to_replay)
        history = np.array(self.rows, dtype=HISTORY_DTYPE) if self.callback is not None else None
        return self.callback is None or self.callback(self.model, history) is not False

    def _evaluate(self) -> None:
        """The policy now, acting deterministically for one episode (a row of evaluations.json)."""
        statistics = agent_files.normalizer_state(self.agent_env) if self.normalize else None
        policy = deterministic_return(self.model, self.env_id, self.env_kwargs, statistics)
        self.evaluations.append((len(self.rows), self.used(), time.perf_counter() - self.started, self.cpu(), policy))
        self.folder.write_evaluations(self.evaluations)

    def save_checkpoint(self, model) -> None:
        """The agent's files (named by the episode count), then checkpoint.pkl naming them."""
        import torch

        folder, tag, files = self.folder, len(self.rows), {}
        agent, buffer, statistics = CHECKPOINT_FILES
        writers = {agent: lambda path: agent_files.save_agent(model, path)}
        if getattr(model, "replay_buffer", None) is not None:  # off-policy agents
            writers[buffer] = lambda path: agent_files.write_state(path, agent_files.buffer_state(model))
        if self.normalize:
            writers[statistics] = lambda path: agent_files.write_state(path, agent_files.normalizer_state(self.agent_env))
        for kind, write in writers.items():
            stem, suffix = kind.split(".")
            path = folder.path / f"{stem}-{tag}.{suffix}"
            write(path)
            files[stem] = path.name
        randomness = {"torch": torch.get_rng_state().numpy(), "numpy": np.random.get_state(),
                      "python": random.getstate(), "action_space": model.action_space.np_random.bit_generator.state}
        folder.write_checkpoint({"done": len(self.rows), "rows": self.rows, "best": self.best,
                                 "elapsed": time.perf_counter() - self.started, "cpu": self.cpu(),
                                 "files": files, "evaluations": self.evaluations,
                                 "learner": {"total": self.total, "since_evaluation": self.since_evaluation,
                                             "random": randomness, "envs": self.twins.env_method("state"),
                                             "agent": agent_files.agent_state(model)}})
        self._drop_checkpoint_files(keep=files.values())  # the checkpoint before is not needed any more
        self.checkpointed = files

    def _drop_checkpoint_files(self, keep: Iterable[str] = ()) -> None:
        """The agent files of the last checkpoint, but those named in ``keep``."""
        for name in self.checkpointed.values():
            if name not in keep:
                (self.folder.path / name).unlink(missing_ok=True)

    def _finish(self, model) -> None:
        """The final policy evaluated (unless just evaluated) and saved, and the folder's status. A run
        that used its budget drops its last checkpoint's files: it cannot resume, and a replay buffer
        is the largest file a run writes (SAC's: hundreds of MB)."""
        spent = self.used()
        if not self.evaluations or self.evaluations[-1][0] != len(self.rows):
            self._evaluate()
        agent_files.save_agent(model, self.folder.path / "policy.zip")
        if self.normalize:
            agent_files.write_state(self.folder.path / "vecnormalize.npz", agent_files.normalizer_state(self.agent_env))
        finished = spent >= self.steps
        self.folder.write_status(done=len(self.rows), steps=spent, retried=0, finished=finished)
        if finished:
            self._drop_checkpoint_files()


def _checkpointing(agent_class: type, run: PerStepRun) -> type:
    """``agent_class`` checkpointing ``run`` at the start of a rollout when one is due: the learner is
    whole there, before the rollout's first random draw (gSDE resamples its noise even before SB3's
    rollout-start callback, which is why this is not a callback)."""

    class Checkpointing(agent_class):
        def collect_rollouts(self, *args, **kwargs):
            if run.checkpoint_due:
                run.save_checkpoint(self)
                run.checkpoint_due = False
            return super().collect_rollouts(*args, **kwargs)

    return Checkpointing
