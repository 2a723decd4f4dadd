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
    not apply); see :mod:`bsr_gym.optimizers.per_step`. The history has a row per evaluation (per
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
        from bsr_gym.optimizers.per_step import learn_per_step

        return learn_per_step(env_id, optimizer, steps or (budget or 1000) * episode_steps, seed, callback,
                              env_kwargs, out, resume, checkpoint_every=checkpoint_every, **hyperparameters)
    genome = probe.unwrapped.genome
    probe.close()
    check_executor(workers, executor, address)  # before anything is made, so a bad start leaves nothing behind
    if isinstance(optimizer, str) and not resume:  # a resumed run's optimizer comes from its checkpoint
        check_name(optimizer)
    if budget is None:
        budget = -(-int(steps) // episode_steps) if steps is not None else 1000
    config = {"env_id": env_id, "optimizer": optimizer if isinstance(optimizer, str) else optimizer.name,
              "seed": seed, "budget": budget, "steps": steps, "hyperparameters": hyperparameters,
              "env_kwargs": env_kwargs or {}}

    history = np.zeros(budget, dtype=HISTORY_DTYPE)  # grows when a steps budget allows more
    done, used, best, best_info, elapsed_before, cpu_before = 0, 0, -np.inf, {}, 0.0, 0.0
    asked = ""  # the SHA-256 chain of every controller asked for (optimizers resumed by replay): see replay()
    folder = None

    def new_optimizer() -> Optimizer:
        return optimizer if isinstance(optimizer, Optimizer) else make(optimizer, genome, seed=seed, budget=budget,
                                                                       **hyperparameters)

    if resume:
        if out is None:
            raise ValueError("resume=True needs the run folder as out=")
        folder = RunFolder(out)
        saved = folder.config
        if folder.status().get("resumable") is False:
            raise ValueError(f"{out} cannot be resumed: its optimizer {saved.get('optimizer')!r} wrote no checkpoints "
                             "(supports_checkpoint is False, or its state is not data; its history and best.json "
                             "are complete as far as it ran)")
        check_same_run(saved, config)
        folder.lock()
    try:  # a resume that fails here (a damaged checkpoint, workers that do not start) frees the folder
        if folder is not None and folder.has_checkpoint:
            state = folder.checkpoint()
            done, best, best_info = state["done"], state["best"], state["best_info"]
            history = _room(history, done)
            history[:done], elapsed_before = current_history(state["history"]), state["elapsed"]
            cpu_before = state.get("cpu", np.nan)  # a checkpoint from before the cpu column: unknown from here on
            used = max(int(history["steps"][done - 1]), 0) if done else 0
            opt = new_optimizer()  # as the run made it, then brought to the checkpoint from data alone
            if state["optimizer"] is None:  # an optimizer that resumes by replay (its checkpoint holds only the history)
                asked = replay(opt, history[:done], budget, steps, episode_steps, state["asked"], out)
            else:
                load_state(opt, state["optimizer"], out)
            folder.rewrite_history(history[:done])  # drop rows evaluated after the checkpoint
            if opt.best_x is not None:  # and best.json as of the checkpoint, whatever became of the file since
                folder.write_best(float(opt.best_fitness), opt.best_x, best_info, genome.decode(opt.best_x))
        else:  # a new run, or one killed before its first checkpoint: from the start
            opt = new_optimizer()
            if folder is not None:
                folder.rewrite_history(history[:0])
        if opt.needs_infos and "record_senses" not in (env_kwargs or {}):
            env_kwargs = {**(env_kwargs or {}), "record_senses": True}  # for the relevance heuristic
        # the workers before a new folder: a start that fails (workers, a cluster) leaves nothing behind
        evaluator = make_evaluator(env_id, workers, env_kwargs, executor, address)
        if folder is None and out is not None:
            try:
                folder = RunFolder.create(out, config)
            except BaseException:
                evaluator.close()
                raise
    except BaseException:
        if folder is not None:
            folder.unlock()
        raise
    start, cpu_start = time.perf_counter() - elapsed_before, time.process_time() - cpu_before
    since_checkpoint = 0
    resumable = opt.supports_checkpoint or opt.resumes_by_replay

    def more() -> bool:
        return used < steps if steps is not None else done < budget

    try:
        while more():
            batch = opt.ask(min(opt.batch_size, room_left(budget, steps, done, used, episode_steps)))
            if opt.resumes_by_replay:
                asked = chained(asked, batch)
            fitness, infos = evaluator(batch)
            opt.tell(batch, fitness, infos)
            elapsed = time.perf_counter() - start
            cpu = time.process_time() - cpu_start + evaluator.worker_cpu
            first, improved = done, False
            history = _room(history, done + len(fitness))
            for value, info in zip(fitness, infos):
                if value > best:
                    best, best_info, improved = value, info, True
                used += int(info.get("steps", episode_steps))
                history[done] = (done, value, best, elapsed, used, cpu)
                done += 1
            since_checkpoint += done - first
            if folder is not None:
                folder.append_history(history[first:done])
                if improved:
                    folder.write_best(float(opt.best_fitness), opt.best_x, best_info, genome.decode(opt.best_x))
                if (since_checkpoint >= checkpoint_every or not more()) and resumable:
                    try:
                        saved = None if opt.resumes_by_replay else opt.state_dict()  # None: resumed by replay
                        folder.write_checkpoint({"optimizer": saved, "done": done, "best": best,
                                                 "best_info": best_info, "asked": asked,
                                                 "history": history[:done].copy(), "elapsed": elapsed, "cpu": cpu})
                    except NotData as error:
                        resumable = False
                        warnings.warn(f"{opt.name}'s state is not data ({error}); the run goes on and keeps its history "
                                      "and best controller, but it cannot be resumed", RuntimeWarning, stacklevel=2)
                    folder.write_status(done=done, steps=used, retried=evaluator.retried, finished=not more(),
                                        resumable=resumable)
                    since_checkpoint = 0
            if callback is not None and callback(opt, history[:done]) is False:
                break
    finally:
        retried = evaluator.retried
        evaluator.close()
        opt.close()
        if folder is not None:
            folder.unlock()
    if folder is not None:
        folder.write_status(done=done, steps=used, retried=retried, finished=not more(), resumable=resumable)
    return Result(
        env_id=env_id, optimizer=opt.name, seed=seed, budget=budget, best_x=opt.best_x,
        best_fitness=float(opt.best_fitness), best_info=best_info, controller=genome.decode(opt.best_x),
        history=history[:done], seconds=time.perf_counter() - start, retried=retried, hyperparameters=hyperparameters,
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
