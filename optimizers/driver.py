"""``optimize()``: one driver for every optimizer, ours or a plug-in's."""
from __future__ import annotations

import hashlib
import os
import time
import warnings
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from bsr_gym.optimizers.base import Optimizer, check_name, make
from bsr_gym.optimizers.evaluation import check_executor, make_evaluator
from bsr_gym.optimizers.result import Result
from bsr_gym.optimizers.run_folder import HISTORY_DTYPE, RunFolder, check_same_run, current_history
from bsr_gym.optimizers.saved_state import NotData


def load_history(folder: str | os.PathLike) -> np.ndarray:
    """The per-evaluation history of a run folder, as the structured array of :class:`Result`."""
    return RunFolder(folder).history()


def optimize(
    env_id: str,
    optimizer: str | Optimizer = "sphc",
    budget: int | None = None,
    seed: int = 0,
    workers: int | None = None,
    callback: Callable[[Optimizer, np.ndarray], bool | None] | None = None,
    env_kwargs: dict | None = None,
    out: str | os.PathLike | None = None,
    resume: bool = False,
    checkpoint_every: int = 500,
    executor: str = "process",
    address: str | None = None,
    steps: int | None = None,
    **hyperparameters: Any,
) -> Result:
    """Search ``env_id`` for ``budget`` evaluations (default 1000) or ``steps`` simulation steps.

    ``optimizer`` is a registry name (hyperparameters as keywords) or a ready instance.
    ``workers`` local processes (default: all cores; 1 = this process) or, with
    ``executor="ray"``, Ray tasks on the cluster at ``address`` evaluate each asked batch. The
    batch size is the optimizer's own, so a seed gives the same run for any workers or executor.
    ``callback(optimizer, history)`` runs after every told batch; returning False stops early.

    ``steps`` budgets simulation steps instead, the currency shared with per-step agents: the run
    stops after the batch that used them up (evaluations that end early, by a fall, cost less),
    and the optimizer plans for ``steps / n_steps`` evaluations unless ``budget`` says otherwise.
    On a per-step twin (``BSR/RexWalkControl-v0``) ``optimizer`` is an SB3 agent (``ppo``, ``sac``,
    ``td3``) acting at every control step, learning in this process (``workers`` and ``executor`` do
    not apply); see :mod:`bsr_gym.optimizers.agents.per_step`. The history has a row per evaluation (per
    episode on a twin) with the simulation steps used so far.

    ``out`` writes a run folder (``bsr_gym.optimizers.run_folder``) as the run goes, with a checkpoint
    every ``checkpoint_every`` evaluations; ``resume=True`` continues the run in ``out`` from its
    last checkpoint and ends with the same result as an uninterrupted run.
    """
    for name, value in (("budget", budget), ("steps", steps)):
        if value is not None and int(value) < 1:
            raise ValueError(f"{name} must be a positive integer, got {value}")
    if not isinstance(env_id, str) or env_id not in gym.registry:
        import bsr_gym

        raise ValueError(f"unknown env {env_id!r}; valid: {', '.join([*bsr_gym.ENV_SPECS, *bsr_gym.CONTROL_SPECS])}")
    probe = make_probe(env_id, env_kwargs)
    episode_steps = probe.unwrapped.n_steps
    if hasattr(probe.unwrapped, "motion_env"):  # a per-step twin: an SB3 agent learning in this process
        probe.close()
        if (workers is not None and workers != 1) or executor != "process":
            raise ValueError(f"a per-step agent learns on {env_id} in this process: workers and executors do not "
                             f"apply (got workers={workers}, executor={executor!r}); more twins are n_envs, each "
                             "in a process of its own with vec_env='subproc' (--hp vec_env=subproc)")
        from bsr_gym.optimizers.agents.per_step import learn_per_step

        return learn_per_step(env_id, optimizer, steps or (budget or 1000) * episode_steps, seed, callback,
                              env_kwargs, out, resume, checkpoint_every=checkpoint_every, **hyperparameters)
    genome = probe.unwrapped.genome
    probe.close()
    check_executor(workers, executor, address)  # before anything is made, so a bad start leaves nothing behind
    if isinstance(optimizer, str) and not resume:  # a resumed run's optimizer comes from its checkpoint
        check_name(optimizer)
    search = Search(env_id, genome, episode_steps, optimizer, budget, seed, env_kwargs, out, checkpoint_every, steps,
                    hyperparameters)
    search.start(resume, workers, executor, address)
    try:
        while search.more():
            search.step()
            if callback is not None and callback(search.opt, search.history[:search.done]) is False:
                break
    finally:
        search.close()
    return search.result()


class Search:
    """One search, as ``optimize()`` runs it: made from its arguments, it starts (anew or from its
    folder's checkpoint), evaluates a batch at a time, checkpoints between batches and ends with a
    :class:`Result`. Its state is the run's: the optimizer, the history and the counters."""

    def __init__(self, env_id: str, genome, episode_steps: int, optimizer: str | Optimizer, budget: int | None,
                 seed: int, env_kwargs: dict | None, out: str | os.PathLike | None, checkpoint_every: int,
                 steps: int | None, hyperparameters: dict[str, Any]) -> None:
        if budget is None:
            budget = -(-int(steps) // episode_steps) if steps is not None else 1000
        self.env_id, self.genome, self.episode_steps, self.seed = env_id, genome, episode_steps, seed
        self.budget, self.steps, self.env_kwargs, self.out = budget, steps, env_kwargs, out
        self.checkpoint_every, self.hyperparameters, self._optimizer = checkpoint_every, hyperparameters, optimizer
        self.config = {"env_id": env_id, "optimizer": optimizer if isinstance(optimizer, str) else optimizer.name,
                       "seed": seed, "budget": budget, "steps": steps, "hyperparameters": hyperparameters,
                       "env_kwargs": env_kwargs or {}}
        self.history = np.zeros(budget, dtype=HISTORY_DTYPE)  # grows when a steps budget allows more
        self.done, self.used, self.best, self.best_info = 0, 0, -np.inf, {}
        self.asked = ""  # the SHA-256 chain of every controller asked for (optimizers resumed by replay): see replay()
        self.folder, self.opt, self.evaluator = None, None, None
        self._elapsed_before, self._cpu_before, self._since_checkpoint, self.resumable = 0.0, 0.0, 0, False

    def _new_optimizer(self) -> Optimizer:
        if isinstance(self._optimizer, Optimizer):
            return self._optimizer
        return make(self._optimizer, self.genome, seed=self.seed, budget=self.budget, **self.hyperparameters)

    def start(self, resume: bool, workers: int | None, executor: str, address: str | None) -> None:
        """The optimizer, made anew or brought to the folder's checkpoint; the evaluators; the folder."""
        out = self.out
        if resume:
            if out is None:
                raise ValueError("resume=True needs the run folder as out=")
            self.folder = RunFolder(out)
            saved = self.folder.config
            if self.folder.status().get("resumable") is False:
                raise ValueError(f"{out} cannot be resumed: its optimizer {saved.get('optimizer')!r} wrote no checkpoints "
                                 "(supports_checkpoint is False, or its state is not data; its history and best.json "
                                 "are complete as far as it ran)")
            check_same_run(saved, self.config)
            self.folder.lock()
        try:  # a resume that fails here (a damaged checkpoint, workers that do not start) frees the folder
            if self.folder is not None and self.folder.has_checkpoint:
                self._restore(self.folder.checkpoint())
            else:  # a new run, or one killed before its first checkpoint: from the start
                self.opt = self._new_optimizer()
                if self.folder is not None:
                    self.folder.rewrite_history(self.history[:0])
            if self.opt.needs_infos and "record_senses" not in (self.env_kwargs or {}):
                self.env_kwargs = {**(self.env_kwargs or {}), "record_senses": True}  # for the relevance heuristic
            # the workers before a new folder: a start that fails (workers, a cluster) leaves nothing behind
            self.evaluator = make_evaluator(self.env_id, workers, self.env_kwargs, executor, address)
            if self.folder is None and out is not None:
                try:
                    self.folder = RunFolder.create(out, self.config)
                except BaseException:
                    self.evaluator.close()
                    raise
        except BaseException:
            if self.folder is not None:
                self.folder.unlock()
            raise
        self._start = time.perf_counter() - self._elapsed_before
        self._cpu_start = time.process_time() - self._cpu_before
        self.resumable = self.opt.supports_checkpoint or self.opt.resumes_by_replay

    def _restore(self, state: dict) -> None:
        """The run as its checkpoint left it: counters, history, best, and the optimizer made anew and
        brought there from data alone (or by replaying the history, for those that resume by replay)."""
        self.done, self.best, self.best_info = state["done"], state["best"], state["best_info"]
        self.history = _room(self.history, self.done)
        self.history[:self.done], self._elapsed_before = current_history(state["history"]), state["elapsed"]
        self._cpu_before = state.get("cpu", np.nan)  # a checkpoint from before the cpu column: unknown from here on
        self.used = max(int(self.history["steps"][self.done - 1]), 0) if self.done else 0
        self.opt = opt = self._new_optimizer()
        if state["optimizer"] is None:  # an optimizer that resumes by replay (its checkpoint holds only the history)
            self.asked = replay(opt, self.history[:self.done], self.budget, self.steps, self.episode_steps,
                                state["asked"], self.out)
        else:
            load_state(opt, state["optimizer"], self.out)
        self.folder.rewrite_history(self.history[:self.done])  # drop rows evaluated after the checkpoint
        if opt.best_x is not None:  # and best.json as of the checkpoint, whatever became of the file since
            self.folder.write_best(float(opt.best_fitness), opt.best_x, self.best_info, self.genome.decode(opt.best_x))

    def more(self) -> bool:
        """Whether the budget (of evaluations, or of simulation steps) has room left."""
        return self.used < self.steps if self.steps is not None else self.done < self.budget

    def step(self) -> None:
        """One batch: asked, evaluated, told, recorded, and checkpointed when it is time."""
        opt, room = self.opt, room_left(self.budget, self.steps, self.done, self.used, self.episode_steps)
        batch = opt.ask(min(opt.batch_size, room))
        if opt.resumes_by_replay:
            self.asked = chained(self.asked, batch)
        fitness, infos = self.evaluator(batch)
        opt.tell(batch, fitness, infos)
        elapsed = time.perf_counter() - self._start
        cpu = time.process_time() - self._cpu_start + self.evaluator.worker_cpu
        first, improved = self.done, False
        self.history = _room(self.history, self.done + len(fitness))
        for value, info in zip(fitness, infos):
            if value > self.best:
                self.best, self.best_info, improved = value, info, True
            self.used += int(info.get("steps", self.episode_steps))
            self.history[self.done] = (self.done, value, self.best, elapsed, self.used, cpu)
            self.done += 1
        self._since_checkpoint += self.done - first
        if self.folder is not None:
            self.folder.append_history(self.history[first:self.done])
            if improved:
                self.folder.write_best(float(opt.best_fitness), opt.best_x, self.best_info, self.genome.decode(opt.best_x))
            if (self._since_checkpoint >= self.checkpoint_every or not self.more()) and self.resumable:
                self.checkpoint(elapsed, cpu)

    def checkpoint(self, elapsed: float, cpu: float) -> None:
        """The run's state into its folder (between batches only), then its status."""
        opt = self.opt
        try:
            saved = None if opt.resumes_by_replay else opt.state_dict()  # None: resumed by replay
            self.folder.write_checkpoint({"optimizer": saved, "done": self.done, "best": self.best,
                                          "best_info": self.best_info, "asked": self.asked,
                                          "history": self.history[:self.done].copy(), "elapsed": elapsed, "cpu": cpu})
        except NotData as error:
            self.resumable = False
            warnings.warn(f"{opt.name}'s state is not data ({error}); the run goes on and keeps its history "
                          "and best controller, but it cannot be resumed", RuntimeWarning, stacklevel=4)
        self.folder.write_status(done=self.done, steps=self.used, retried=self.evaluator.retried,
                                 finished=not self.more(), resumable=self.resumable)
        self._since_checkpoint = 0

    def close(self) -> None:
        """The evaluators and the optimizer released, the folder unlocked (also after an error)."""
        self.retried = self.evaluator.retried
        self.evaluator.close()
        self.opt.close()
        if self.folder is not None:
            self.folder.unlock()

    def result(self) -> Result:
        """What the run found (after :meth:`close`); the folder's status says whether it finished."""
        if self.folder is not None:
            self.folder.write_status(done=self.done, steps=self.used, retried=self.retried, finished=not self.more(),
                                     resumable=self.resumable)
        opt = self.opt
        return Result(
            env_id=self.env_id, optimizer=opt.name, seed=self.seed, budget=self.budget, best_x=opt.best_x,
            best_fitness=float(opt.best_fitness), best_info=self.best_info, controller=self.genome.decode(opt.best_x),
            history=self.history[:self.done], seconds=time.perf_counter() - self._start, retried=self.retried,
            hyperparameters=self.hyperparameters,
        )


def room_left(budget: int, steps: int | None, done: int, used: int, episode_steps: int) -> int:
    """How many evaluations the run may still ask for: an evaluation costs at most ``episode_steps``,
    so a steps budget is never overshot by more than one."""
    return -(-(steps - used) // episode_steps) if steps is not None else budget - done


def replay(opt: Optimizer, history: np.ndarray, budget: int, steps: int | None, episode_steps: int,
           asked: str, out: str | os.PathLike) -> str:
    """Bring a new optimizer (``resumes_by_replay``) to where ``history`` left its run: asked as the
    run asked it, in batches of the same sizes, and told the recorded fitness, without simulating.
    A replay that asks for other controllers than the run did (the run's chain of them is ``asked``;
    its libraries changed since) is refused. Returns the chain, for the run to go on with."""
    done, used, replayed = 0, 0, ""
    try:
        while done < len(history):
            batch = opt.ask(min(opt.batch_size, room_left(budget, steps, done, used, episode_steps)))
            replayed = chained(replayed, batch)
            told = history[done:done + len(batch)]
            if len(told) < len(batch):
                raise ValueError(f"cannot resume {out}: its checkpoint ends inside a batch of {opt.name}")
            taken = np.diff(np.r_[used, told["steps"]]).astype(int)
            opt.tell(batch, told["fitness"], [{"steps": int(n)} for n in taken])
            done, used = done + len(batch), int(told["steps"][-1])
        if replayed != asked:
            raise ValueError(f"cannot resume {out}: replayed, {opt.name} asked for other controllers than the run "
                             "did (was it started with other library versions?); start it again in a new folder")
    except BaseException:
        opt.close()
        raise
    return replayed


def load_state(opt: Optimizer, state: dict, out: str | os.PathLike) -> None:
    """``opt.load_state_dict(state)``; a state that does not fit the optimizer is a ValueError naming the folder."""
    try:
        opt.load_state_dict(state)
    except (ValueError, TypeError, KeyError, AttributeError) as error:
        opt.close()
        raise ValueError(f"cannot resume {out}: its checkpoint does not fit {opt.name} ({error})") from None


def chained(digest: str, batch: np.ndarray) -> str:
    """``digest`` (a SHA-256 chain of controllers, "" for none) extended by ``batch``."""
    return hashlib.sha256(digest.encode() + np.ascontiguousarray(batch, float).tobytes()).hexdigest()


def make_probe(env_id: str, env_kwargs: dict | None) -> gym.Env:
    """The env, made once to read its genome; a keyword it does not take is a ValueError naming it."""
    try:
        return gym.make(env_id, **(env_kwargs or {}))
    except TypeError as error:
        import re

        named = re.search(r"unexpected keyword argument '(\w+)'", str(error))
        what = f"unknown env keyword {named.group(1)!r}" if named else f"bad env keyword ({error})"
        raise ValueError(f"{env_id}: {what}; the keywords of each env are in docs/envs.md") from None


def _room(history: np.ndarray, n: int) -> np.ndarray:
    """``history`` with room for at least ``n`` rows (doubling, so growth costs O(rows))."""
    if n <= len(history):
        return history
    grown = np.zeros(max(n, 2 * len(history)), dtype=history.dtype)
    grown[: len(history)] = history
    return grown
