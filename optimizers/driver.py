"""``optimize()``: one driver for every optimizer, ours or a plug-in's."""
from __future__ import annotations

import csv
import dataclasses
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from optimizers.base import Optimizer, make
from optimizers.evaluation import make_evaluator

HISTORY_FIELDS = ("index", "fitness", "best", "elapsed")


@dataclass
class Result:
    """What a run found, and every evaluation it made on the way."""

    env_id: str
    optimizer: str
    seed: int
    budget: int
    best_x: np.ndarray
    best_fitness: float
    best_info: dict
    controller: Any
    history: np.ndarray  # structured: index, fitness, best (so far), elapsed (s)
    seconds: float
    hyperparameters: dict = field(default_factory=dict)

    def save(self, folder: str | os.PathLike) -> Path:
        """Write config.json, history.csv and best.json into ``folder`` (each atomically)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        config = {"env_id": self.env_id, "optimizer": self.optimizer, "seed": self.seed,
                  "budget": self.budget, "hyperparameters": self.hyperparameters}
        _write_atomic(folder / "config.json", json.dumps(config, indent=2, default=_jsonable))
        rows = "\n".join(",".join(repr(v.item()) for v in row) for row in self.history)
        _write_atomic(folder / "history.csv", ",".join(HISTORY_FIELDS) + "\n" + rows + "\n")
        best = {"fitness": self.best_fitness, "x": self.best_x.tolist(), "seconds": self.seconds,
                "info": self.best_info, "controller": self.controller}
        _write_atomic(folder / "best.json", json.dumps(best, indent=1, default=_jsonable))
        return folder


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return dataclasses.asdict(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def _write_atomic(path: Path, text: str) -> None:
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def load_history(folder: str | os.PathLike) -> np.ndarray:
    """The history of a saved run, as the structured array of :class:`Result`."""
    path = Path(folder) / "history.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{folder} is not a bsr-gym run folder: it has no history.csv")
    with path.open() as handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if tuple(header or ()) != HISTORY_FIELDS:
            raise ValueError(f"{path}: expected columns {','.join(HISTORY_FIELDS)}, got {header}")
        rows = [tuple(map(float, row)) for row in reader if row]
    return np.array(rows, dtype=_HISTORY_DTYPE)


_HISTORY_DTYPE = np.dtype([("index", np.int64), ("fitness", float), ("best", float), ("elapsed", float)])


def optimize(
    env_id: str,
    optimizer: str | Optimizer = "sphc",
    budget: int = 1000,
    seed: int = 0,
    workers: int = 1,
    callback: Callable[[Optimizer, np.ndarray], bool | None] | None = None,
    env_kwargs: dict | None = None,
    out: str | os.PathLike | None = None,
    **hyperparameters: Any,
) -> Result:
    """Search ``env_id`` for ``budget`` evaluations and return the :class:`Result`.

    ``optimizer`` is a registry name (hyperparameters as keywords) or a ready instance.
    ``workers`` processes evaluate each asked batch; the batch size is the optimizer's own, so
    the result for a seed is the same for any number of workers. ``callback(optimizer, history)``
    runs after every told batch; returning False stops the run early. ``out`` saves the result.
    """
    if budget < 1:
        raise ValueError(f"budget must be >= 1 evaluations, got {budget}")
    probe = gym.make(env_id, **(env_kwargs or {})) if isinstance(env_id, str) else None
    if probe is None:
        raise ValueError(f"env_id must be a registered id such as 'BSR/MrJelloJump-v0', got {env_id!r}")
    genome = probe.unwrapped.genome
    probe.close()
    opt = optimizer if isinstance(optimizer, Optimizer) else make(optimizer, genome, seed=seed, budget=budget, **hyperparameters)
    evaluator = make_evaluator(env_id, workers, env_kwargs)
    history = np.zeros(budget, dtype=_HISTORY_DTYPE)
    done, best_info, best = 0, {}, -np.inf
    start = time.perf_counter()
    try:
        while done < budget:
            batch = opt.ask(min(opt.batch_size, budget - done))
            fitness, infos = evaluator(batch)
            opt.tell(batch, fitness, infos)
            elapsed = time.perf_counter() - start
            for value, info in zip(fitness, infos):
                if value > best:
                    best, best_info = value, info
                history[done] = (done, value, best, elapsed)
                done += 1
            if callback is not None and callback(opt, history[:done]) is False:
                break
    finally:
        evaluator.close()
        opt.close()
    history = history[:done]
    result = Result(
        env_id=env_id, optimizer=opt.name, seed=seed, budget=budget, best_x=opt.best_x,
        best_fitness=float(opt.best_fitness), best_info=best_info, controller=genome.decode(opt.best_x),
        history=history, seconds=time.perf_counter() - start, hyperparameters=hyperparameters,
    )
    if out is not None:
        result.save(out)
    return result
