"""Run a suite: one resumable run folder per (task, optimizer, seed) cell under the output folder.

``out/runs/<task>/<optimizer>/seed-<s>/`` is an ordinary run folder (``bsr-gym replay`` and
``plot`` read it). A finished cell is read, never run again; an unfinished one resumes from its
last checkpoint (bit for bit the run left alone), and one killed before its first checkpoint starts
again; a task with a held-out set also plays the cell's best controller there once, into
``held_out.json``. So a benchmark killed at any moment and started again with the same command ends with the
runs, and the report, of one that was never stopped. With the process executor, ``workers``
cells run at once, each in a process of its own; with Ray, the cells run one after another and
each spreads its evaluations over the cluster. A seed gives the same cell either way.
"""
from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import shutil
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from bsr_gym.suites.records import Curve, Record
from bsr_gym.suites.suite import Suite, Task

CHECKPOINT_EVERY = 100  # evaluations: a killed cell loses at most this many


@dataclass(frozen=True, eq=False)
class Cell:
    """One run of a benchmark: a task, an optimizer (with its hyperparameters) and a seed."""

    task: Task
    optimizer: str
    seed: int
    hyperparameters: tuple[tuple[str, Any], ...] = ()

    def folder(self, out: Path) -> Path:
        return out / "runs" / self.task.name / self.optimizer / f"seed-{self.seed}"


def cells(suite: Suite, optimizers: list[str], seeds: list[int] | None = None,
          hyperparameters: dict[str, dict[str, Any]] | None = None) -> list[Cell]:
    """Every cell of a suite for ``optimizers``, over ``seeds`` (default: the suite's)."""
    hyperparameters = hyperparameters or {}
    return [Cell(task, name, seed, tuple(sorted(hyperparameters.get(name, {}).items())))
            for task in suite.tasks for name in optimizers for seed in (suite.seeds if seeds is None else seeds)]


def run_cell(cell: Cell, out: Path, executor: str = "process", address: str | None = None,
             workers: int = 1) -> Curve:
    """The cell's curve: read from its finished folder, or run (resumed where it stopped)."""
    from bsr_gym import optimizers
    from bsr_gym.optimizers.run_folder import RunFolder

    folder = cell.folder(out)
    run = RunFolder(folder)
    if folder.is_dir() and run.finished:
        return _with_held_out(Curve.of_history(run.history(), cell.task.unit), cell, run)
    resume = folder.is_dir() and run.has_checkpoint
    if folder.is_dir() and not resume:  # killed before its first checkpoint: nothing to resume from
        run.lock()  # refused if a live process still runs it
        shutil.rmtree(folder)
    env, env_kwargs = cell.task.env_for(cell.optimizer)
    if env != cell.task.env:  # an SB3 agent on the task's per-step twin: it learns in this process
        workers, executor, address = 1, "process", None
    result = optimizers.optimize(env, cell.optimizer, seed=cell.seed, workers=workers, env_kwargs=env_kwargs, out=folder,
                                 resume=resume, checkpoint_every=CHECKPOINT_EVERY, executor=executor, address=address,
                                 **cell.task.budget_keywords(), **dict(cell.hyperparameters))
    return _with_held_out(Curve.of_history(result.history, cell.task.unit), cell, run)


def _with_held_out(curve: Curve, cell: Cell, run) -> Curve:
    """The curve with its best controller's result on the task's held-out set (played once, then
    read from held_out.json in the cell's folder)."""
    from bsr_gym.optimizers.run_folder import write_atomic
    from bsr_gym.robustness import agent_robustness_report, robustness_report

    if cell.task.held_out is None:
        return curve
    path = run.path / "held_out.json"
    if not path.is_file():
        x = run.best()["x"]
        report = (agent_robustness_report(run.path, cell.task.held_out) if x is None else
                  robustness_report(cell.task.env, np.asarray(x), cell.task.env_kwargs, cell.task.held_out, footfalls=False))
        write_atomic(path, json.dumps({"set": cell.task.held_out, "survived": report.survival_rate,
                                       "fitness": float(np.mean([r.fitness for r in report.results]))}) + "\n")
    saved = json.loads(path.read_text())
    return dataclasses.replace(curve, held_out=(float(saved["survived"]), float(saved["fitness"])))


def _run_in_worker(arguments: tuple) -> Curve:
    import warnings

    warnings.simplefilter("ignore")  # the driver said each warning once; a worker would repeat it per cell
    return run_cell(*arguments)


def run_suite(suite: Suite, optimizers: list[str], out: str | Path, seeds: list[int] | None = None,
              workers: int = 1, executor: str = "process", address: str | None = None,
              hyperparameters: dict[str, dict[str, Any]] | None = None,
              progress: Callable[[Cell], None] | None = None, machine: dict | None = None) -> dict[str, Record]:
    """Run (or read) every cell; the curves of each optimizer as a :class:`Record`.
    ``progress(cell)`` is called as each cell is done."""
    out = Path(out)
    todo = cells(suite, optimizers, seeds, hyperparameters)
    curves: list[Curve | None] = [None] * len(todo)  # by the cell's place in the suite, however they end
    if executor == "process" and workers > 1:
        from bsr_gym.optimizers.evaluation import exit_with_parent

        context = multiprocessing.get_context("spawn")  # no state of this process's simulators in the workers
        # a driver killed alone takes its workers along: left running, they would hold their cells' locks
        with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=exit_with_parent,
                                 initargs=(os.getpid(),)) as pool:
            futures = {pool.submit(_run_in_worker, (cell, out)): k for k, cell in enumerate(todo)}
            for future in as_completed(futures):
                curves[futures[future]] = future.result()
                if progress:
                    progress(todo[futures[future]])
    else:
        for k, cell in enumerate(todo):
            curves[k] = run_cell(cell, out, executor, address, workers if executor == "ray" else 1)
            if progress:
                progress(cell)
    records = {}
    for name in optimizers:
        mine = [(cell, curve) for cell, curve in zip(todo, curves) if cell.optimizer == name]
        table: dict[str, dict[int, Curve]] = {}
        for cell, curve in mine:
            table.setdefault(cell.task.name, {})[cell.seed] = curve
        hp = dict(mine[0][0].hyperparameters) if mine else {}
        records[name] = Record(suite.label, name, table, {"hyperparameters": hp, **(machine or {})})
    return records
