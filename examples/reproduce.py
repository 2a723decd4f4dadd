"""Rerun every search of the paper's results from scratch, then report and ship the best.

    python examples/reproduce.py                      # every search, then the report
    python examples/reproduce.py --only jello-jump    # one task
    python examples/reproduce.py --report             # no searching: report the run folders
    python examples/reproduce.py --ship               # also copy the winners into bsr_gym/pretrained

Each task is searched once per optimizer (the paper's stochastic population hill climber,
``sphc``, and CMA-ES) with the same budget and seed. Runs are folders under ``--out`` and resume
after a kill. Every new best controller is logged (``improvements.jsonl``) so the report can
say after how many evaluations the first *acceptable* controller, one passing the task's motion
thresholds (:mod:`bsr_gym.metrics`), was found.

Rex's task is three searches in a row, each starting where the previous controllers left him.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import optimizers


@dataclass(frozen=True)
class Search:
    """One task of the reproduction: one or more segments searched one after another."""

    segments: tuple[str, ...]
    budget: int  # evaluations per segment
    env_kwargs: dict = field(default_factory=dict)


SEARCHES = {
    "jello-jump": Search(("BSR/MrJelloJump-v0",), 6000),
    "jello-tumble": Search(("BSR/MrJelloTumble-v0",), 10000),
    "jello-shuffle": Search(("BSR/MrJelloShuffle-v0",), 6000),
    "cujo-bound": Search(("BSR/CujoBound-v0",), 8000),
    "rex-walk-turn-walk": Search(("BSR/RexWalk-v0", "BSR/RexTurn-v0", "BSR/RexWalk-v0"), 3000),
    "bob-sensor": Search(("BSR/BobBiped-v0",), 20000),
    "bob-time": Search(("BSR/BobBiped-v0",), 20000, {"controller": "time"}),
}
OPTIMIZERS = ("sphc", "cmaes")


class ImprovementLog:
    """Appends every new best (evaluation index, fitness, vector) to ``improvements.jsonl``."""

    def __init__(self, folder: Path) -> None:
        self.path, self.best = folder / "improvements.jsonl", -np.inf

    def __call__(self, optimizer, history) -> None:
        if optimizer.best_fitness > self.best:
            self.best = optimizer.best_fitness
            index = int(history["index"][np.argmax(history["fitness"])])
            with open(self.path, "a") as f:
                f.write(json.dumps({"index": index, "fitness": float(self.best), "x": optimizer.best_x.tolist()}) + "\n")


def read_improvements(folder: Path) -> list[dict]:
    """The logged improvements, one per evaluation index (a resumed run logs some twice)."""
    rows = {}
    for line in (folder / "improvements.jsonl").read_text().splitlines():
        row = json.loads(line)
        rows[row["index"]] = row
    return [rows[i] for i in sorted(rows)]


def run_search(name: str, optimizer: str, out: Path, workers: int, seed: int) -> list[dict]:
    """Search (or resume, or just read) every segment of one task; returns one summary per segment."""
    search, prelude, summaries = SEARCHES[name], [], []
    for segment, env_id in enumerate(search.segments):
        folder = out / name / optimizer / f"{segment}-{env_id.split('/')[1]}"
        kwargs = {**search.env_kwargs, **({"prelude": [x.tolist() for x in prelude]} if prelude else {})}
        status = folder / "status.json"
        finished = status.exists() and json.loads(status.read_text()).get("finished")
        if not finished:
            resume = (folder / "checkpoint.pkl").exists()
            if not resume and folder.exists():
                shutil.rmtree(folder)  # killed before its first checkpoint: start it again
            started = time.perf_counter()
            result = optimizers.optimize(env_id, optimizer, budget=search.budget, seed=seed + segment,
                                         workers=workers, env_kwargs=kwargs, out=folder, resume=resume,
                                         callback=ImprovementLog(folder))
            print(f"{name} {optimizer} segment {segment}: best {result.best_fitness:.4f} "
                  f"in {time.perf_counter() - started:.0f} s", flush=True)
        best = json.loads((folder / "best.json").read_text())
        summaries.append({"env_id": env_id, "env_kwargs": kwargs, "folder": str(folder), **best})
        prelude.append(np.array(best["x"], float))
    return summaries


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(SEARCHES), default=list(SEARCHES))
    parser.add_argument("--optimizers", nargs="*", default=list(OPTIMIZERS))
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/reproduce")
    parser.add_argument("--report", action="store_true", help="only report the finished run folders")
    parser.add_argument("--ship", action="store_true", help="copy each task's winner into bsr_gym/pretrained")
    args = parser.parse_args()
    out = Path(args.out)
    if not args.report:
        for name in args.only:
            for optimizer in args.optimizers:
                run_search(name, optimizer, out, args.workers, args.seed)


if __name__ == "__main__":
    main()
