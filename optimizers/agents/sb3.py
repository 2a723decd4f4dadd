"""Stable-Baselines3 agents (PPO, SAC, TD3) as ask/tell optimizers on the one-step env.

SB3 drives its own loop (``model.learn``), so it runs in a background thread against a VecEnv
whose ``step_wait`` hands the agent's actions to :meth:`ask` and waits for :meth:`tell` to bring
the rewards back. Every env step is one evaluation, so the budget in evaluations is the budget
in env steps, and the agent's evaluations go through the same driver, workers and history as
every other optimizer. The learner thread and the caller never run at the same time, and torch
runs on one thread (:func:`one_torch_thread`), so a seed gives the same run on every machine.

The observation is the env's constant zero: on a one-step env the policy is in effect a
learned search distribution over controllers. Defaults chosen for that setting (all overridable
as keywords): small networks, ``log_std_init=-1`` for PPO (an initial spread of 0.37 rather than
1, which would clip most actions to the box corners), short rollouts and early learning starts.
"""
from __future__ import annotations

import contextlib
import copy
import queue
import threading
from collections.abc import Iterator
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from bsr_gym.optimizers.base import Optimizer, register

_STOP, _FINISHED = object(), object()


def silent_logger():
    """An SB3 logger with no outputs. SB3's own, even at ``verbose=0``, makes a folder in the
    temp dir at every ``learn()``: a folder the user did not give to the run."""
    from stable_baselines3.common.logger import Logger

    return Logger(folder=None, output_formats=[])


@contextlib.contextmanager
def one_torch_thread() -> Iterator[None]:
    """Torch on one intra-op thread while an agent learns or acts, then as it was. The order of
    torch's sums, so an agent's result, depends on its thread count (PPO's initial weights moved
    by up to 3e-7 between 1 and 3 threads, and its fitnesses with them), which defaults to the
    machine's cores: on one thread a seed gives the same run on every machine. A second thread buys
    little (SAC's 400-300 networks: 27.6 ms an agent step on one, 21.1 ms on two at 41.4 ms of CPU,
    benchmarks/bench_agent_cost.py), and parallel runs fill the cores better."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


class _Stopped(Exception):
    """Raised inside the learner thread to end ``learn`` when the optimizer closes."""


def _ask_tell_vec_env(dim: int, n_envs: int, requests: queue.Queue, results: queue.Queue):
    from stable_baselines3.common.vec_env import VecEnv

    class AskTellVecEnv(VecEnv):
        """n one-step envs whose steps are answered by ask/tell."""

        def __init__(self) -> None:
            super().__init__(n_envs, gym.spaces.Box(0.0, 1.0, (1,), np.float32),
                             gym.spaces.Box(-1.0, 1.0, (dim,), np.float32))
            self._zeros = np.zeros((n_envs, 1), np.float32)

        def reset(self):
            return self._zeros.copy()

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.clip(np.asarray(actions, float), -1.0, 1.0)

        def step_wait(self):
            requests.put(self._actions)
            answer = results.get()
            if answer is _STOP:
                raise _Stopped
            rewards, infos = answer
            infos = [dict(info, terminal_observation=self._zeros[0].copy()) for info in infos]
            return self._zeros.copy(), np.asarray(rewards, np.float32), np.ones(n_envs, bool), infos

        def close(self) -> None:
            pass

        def get_attr(self, attr_name, indices=None):
            return [None] * n_envs

        def set_attr(self, attr_name, value, indices=None) -> None:
            pass

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * n_envs

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * n_envs

    return AskTellVecEnv()


class SB3Agent(Optimizer):
    """Base of the SB3 optimizers: ``algorithm`` names the SB3 class, ``defaults`` its settings.

    Hyperparameters: any keyword of the SB3 algorithm's constructor; ``n_envs`` (batch size:
    how many actions the agent proposes per ask; PPO only, default 1).
    """

    algorithm: ClassVar[str] = ""
    defaults: ClassVar[dict[str, Any]] = {}  # on the one-step env
    # on a per-step twin (:mod:`bsr_gym.optimizers.agents.per_step`): 48 Hz locomotion on CPU
    per_step_defaults: ClassVar[dict[str, Any]] = {}
    supports_checkpoint = False  # the learner is a live thread mid-rollout: its state is not data, but
    resumes_by_replay = True  # the same seed told the same rewards learns the same, so a resume replays them

    def __init__(self, problem, seed=0, budget=None, n_envs: int = 1, **hp: Any) -> None:
        super().__init__(problem, seed, budget)
        import stable_baselines3

        self.batch_size = int(n_envs)
        self._requests: queue.Queue = queue.Queue()
        self._results: queue.Queue = queue.Queue()
        env = _ask_tell_vec_env(self.dim, self.batch_size, self._requests, self._results)
        settings = copy.deepcopy({**self.defaults, **hp})  # SB3 edits policy_kwargs in place
        settings.update(self.algorithm_settings(settings, budget))
        cls = getattr(stable_baselines3, self.algorithm)
        with one_torch_thread():  # the initial weights too (orthogonal, by a QR decomposition)
            self.model = cls("MlpPolicy", env, seed=self.seed, device="cpu", verbose=0, **settings)
        self.model.set_logger(silent_logger())
        self._total = int(budget) if budget else 10**9
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._proposed: list[np.ndarray] = []  # of the agent's current step, not yet asked for
        self._told_f: list[float] = []  # and the fitness told of it so far
        self._told_infos: list[dict] = []

    def algorithm_settings(self, settings: dict, budget: int | None) -> dict:
        """Settings derived from the budget (e.g. the replay buffer size)."""
        return {}

    def _learn(self) -> None:
        try:
            with one_torch_thread():
                self.model.learn(total_timesteps=self._total)
        except _Stopped:
            pass
        except BaseException as error:  # surfaced to the caller by ask()
            self._error = error
        finally:
            self._requests.put(_FINISHED)

    def ask(self, n: int) -> np.ndarray:
        # the agent proposes n_envs actions at a time; smaller asks are served from them in order
        if not self._proposed:
            if self._told_f:
                raise RuntimeError(f"{self.name}: all {self.batch_size} actions the agent proposed were asked for and "
                                   f"{self.batch_size - len(self._told_f)} of them are not told yet; tell them "
                                   "before asking again")
            self._proposed = list(self._propose())
        batch, self._proposed = self._proposed[:max(n, 1)], self._proposed[max(n, 1):]
        return np.array(batch)

    def _propose(self) -> np.ndarray:
        if self._thread is None:
            self._thread = threading.Thread(target=self._learn, name=f"{self.name}-learner", daemon=True)
            self._thread.start()
        actions = self._requests.get()
        if actions is _FINISHED:
            if self._error is not None:
                raise RuntimeError(f"{self.name} learner failed: {self._error!r}") from self._error
            # learning is over (budget reached): keep sampling the final policy
            zeros = np.zeros((self.batch_size, 1), np.float32)
            self._requests.put(_FINISHED)
            with one_torch_thread():
                return np.clip(self.model.predict(zeros, deterministic=False)[0], -1, 1).astype(float)
        return actions

    def update(self, x: np.ndarray, fitness: np.ndarray, infos: list[dict]) -> None:
        self._told_f.extend(fitness)
        self._told_infos.extend(infos)
        if len(self._told_f) < self.batch_size:
            return  # the agent's step waits for all its n_envs rewards
        if self._thread is not None and self._thread.is_alive():
            self._results.put((np.array(self._told_f), self._told_infos))
        self._told_f, self._told_infos = [], []

    def close(self) -> None:
        if self._thread is not None and self._thread.is_alive():
            self._results.put(_STOP)
            self._thread.join(timeout=60)


@register
class PPOAgent(SB3Agent):
    """SB3 PPO on the one-step env (``ppo``). Defaults: 32-step rollouts, 64-64 networks."""

    name = "ppo"
    algorithm = "PPO"
    defaults = {"n_steps": 32, "batch_size": 32, "n_epochs": 10, "learning_rate": 3e-4, "gamma": 0.0,
                "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.0}}
    per_step_defaults = {"n_steps": 1024, "batch_size": 64, "n_epochs": 10, "learning_rate": 3e-4, "gamma": 0.99,
                         "policy_kwargs": {"net_arch": [64, 64]}}


@register
class SACAgent(SB3Agent):
    """SB3 SAC on the one-step env (``sac``). Defaults: learning starts after 50 evaluations."""

    name = "sac"
    algorithm = "SAC"
    defaults = {"learning_starts": 50, "batch_size": 64, "gamma": 0.0, "policy_kwargs": {"net_arch": [64, 64]}}
    per_step_defaults = {"learning_starts": 1000, "batch_size": 256, "gamma": 0.99, "policy_kwargs": {"net_arch": [64, 64]}}

    def algorithm_settings(self, settings: dict, budget: int | None) -> dict:
        return {"buffer_size": settings.get("buffer_size", max(int(budget or 100_000), 100))}


@register
class TD3Agent(SACAgent):
    """SB3 TD3 on the one-step env (``td3``). Defaults: Gaussian action noise of std 0.2."""

    name = "td3"
    algorithm = "TD3"

    def algorithm_settings(self, settings: dict, budget: int | None) -> dict:
        from stable_baselines3.common.noise import NormalActionNoise

        extra = super().algorithm_settings(settings, budget)
        if "action_noise" not in settings:
            extra["action_noise"] = NormalActionNoise(np.zeros(self.dim), np.full(self.dim, 0.2))
        return extra


def sb3_agents() -> dict[str, type[SB3Agent]]:
    """The one registry's SB3 agents, by name: the same agents search one-step envs and learn twins."""
    from bsr_gym.optimizers.base import registered

    return {name: cls for name, cls in registered().items() if isinstance(cls, type) and issubclass(cls, SB3Agent)}
