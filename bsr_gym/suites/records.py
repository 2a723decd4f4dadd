"""Best-so-far curves: what a benchmark keeps of a run, read from its run folder or from a record.

A curve is the steps of a run's best fitness: ``(spent, best)`` each time the best improved, in
the unit of its task's budget (evaluations, counted from 1, or simulation steps used so far),
and what the run spent in all; on a task with a held-out set, also how the run's best controller
did there. The best at any budget
and the evaluations a run took to reach a target both follow from it. A record (a JSON file,
``format = "bsr-bench-record/v1"``) holds an optimizer's curves over a suite, per task and seed,
with the machine and the command that made them; the package ships the built-in optimizers'
records as the references a new optimizer is compared against.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

RECORD_FORMAT = "bsr-bench-record/v1"
REFERENCES = Path(__file__).parent / "references"
UNITS = ("evaluations", "steps")  # what a task's budget counts


@dataclass(frozen=True)
class Curve:
    """A run's best fitness after each improvement: ``points`` of (spent, best), and what it
    spent in all, in ``unit`` (``"evaluations"`` or ``"steps"``)."""

    points: tuple[tuple[int, float], ...]
    spent: int
    held_out: tuple[float, float] | None = None  # the best controller on its task's held-out set: (share survived, mean fitness)
    unit: str = "evaluations"

    @classmethod
    def of_history(cls, history: np.ndarray, unit: str = "evaluations") -> Curve:
        """From a run folder's history (its ``best`` column, one row per evaluation or episode, and
        its ``steps`` column, the simulation steps used so far)."""
        if unit not in UNITS:
            raise ValueError(f"unit must be one of {UNITS}, got {unit!r}")
        spent = np.arange(1, len(history) + 1) if unit == "evaluations" else np.asarray(history["steps"], np.int64)
        points, best = [], -math.inf
        for used, value in zip(spent.tolist(), np.asarray(history["best"], float).tolist()):
            if value > best:
                points.append((used, value))
                best = value
        return cls(tuple(points), int(spent[-1]) if len(spent) else 0, unit=unit)

    def best_at(self, budget: int) -> float:
        """The best fitness within a budget of ``budget`` (in the curve's unit; -inf before the first)."""
        best = -math.inf
        for used, value in self.points:
            if used > budget:
                break
            best = value
        return best

    def runtime(self, target: float) -> float:
        """What it spent to reach ``target`` (in the curve's unit; inf if it never did)."""
        return next((float(used) for used, value in self.points if value >= target), math.inf)

    def as_json(self) -> dict:
        held_out = {} if self.held_out is None else {"held_out": {"survived": self.held_out[0], "fitness": self.held_out[1]}}
        return {self.unit: self.spent, "points": [[e, v] for e, v in self.points], **held_out}

    @classmethod
    def from_json(cls, data: Any, where: str) -> Curve:
        try:
            units = [unit for unit in UNITS if unit in data]
            if len(units) != 1:
                raise KeyError("evaluations or steps")
            points = tuple((int(e), float(v)) for e, v in data["points"])
            spent = int(data[units[0]])
            held_out = data.get("held_out")
            held_out = None if held_out is None else (float(held_out["survived"]), float(held_out["fitness"]))
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"{where}: a curve is {{evaluations or steps, points: [[spent, best], ...]}} ({error})") from None
        if any(not math.isfinite(v) for _, v in points) or any(b[0] <= a[0] or b[1] <= a[1] for a, b in zip(points, points[1:])):
            raise ValueError(f"{where}: a curve's points must be finite and increase in what was spent and in best")
        return cls(points, spent, held_out, units[0])


@dataclass(frozen=True)
class Record:
    """An optimizer's curves over a suite: ``curves[task][seed]``."""

    suite: str
    optimizer: str
    curves: dict[str, dict[int, Curve]]
    made: dict[str, Any]

    def as_json(self) -> str:
        return json.dumps({"format": RECORD_FORMAT, "suite": self.suite, "optimizer": self.optimizer, "made": self.made,
                           "curves": {task: {str(seed): curve.as_json() for seed, curve in sorted(seeds.items())}
                                      for task, seeds in sorted(self.curves.items())}}, indent=1) + "\n"


def load_record(path: str | Path) -> Record:
    """A record file (JSON only: it runs nothing); a ValueError names what is wrong with it."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not a readable bsr-bench record ({error})") from None
    if not isinstance(data, dict) or data.get("format") != RECORD_FORMAT:
        raise ValueError(f"{path}: format must be {RECORD_FORMAT!r}")
    try:
        curves = {str(task): {int(seed): Curve.from_json(curve, f"{path}: {task} seed {seed}") for seed, curve in seeds.items()}
                  for task, seeds in data["curves"].items()}
        return Record(str(data["suite"]), str(data["optimizer"]), curves, dict(data.get("made", {})))
    except (KeyError, AttributeError, TypeError) as error:
        raise ValueError(f"{path}: a record has suite, optimizer and curves {{task: {{seed: curve}}}} ({error})") from None


def references(suite_label: str) -> dict[str, Record]:
    """The shipped records of a suite (``name@version``), by optimizer."""
    folder = REFERENCES / suite_label.replace("@", "-v")
    return {record.optimizer: record for record in map(load_record, sorted(folder.glob("*.json")))}
