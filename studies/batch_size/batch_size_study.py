"""What a search loses when its batch grows to fill a cluster: same evaluations, bigger batches.

    python studies/batch_size/batch_size_study.py                 # Mr. Jello (numba backend, minutes), then Rex (PyBullet, about half an hour)
    python studies/batch_size/batch_size_study.py --only jello    # or jello-time, rex; --report: only print what the folders hold

A cluster of N cores is only busy when a search asks N evaluations at a time (docs/cluster.md).
Every run here spends the same budget; only the batch changes: CMA-ES's population (its default,
4x and 16x, and 64x on Mr. Jello) and ``sphc``'s batch of mutants per step (1, 16, 64, and 256 on
Mr. Jello). Mr. Jello's jump runs 6,000 evaluations on the numba backend (seconds a run) over 5
seeds; Rex's walk 2,000 on PyBullet over 2 seeds. ``jello-time`` gives the bigger batches as many
generations (steps) as the default batch gets, so 4x and 16x the evaluations: the same wall time
on a cluster as large as the batch. Every run is a run folder under ``--out``, so a
killed study resumes where it stopped and a finished run is read, not run again.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from bsr_gym import optimizers
from bsr_gym.optimizers.run_folder import RunFolder
from bsr_gym.cli.common import OneLineParser

STUDIES = {
    "jello": {"env": "BSR/MrJelloJump-v0", "env_kwargs": {"backend": "numba"}, "budget": 6000, "seeds": 5,
              "runs": [("cmaes", "popsize", [20, 80, 320, 1280], {}),
                       ("sphc", "batch_size", [1, 16, 64, 256], {"initial": 1000, "population": 100})]},
    # as many generations (steps) as the default batch gets in 6,000: the same wall time on a cluster
    # as large as the batch, at 4x and 16x the evaluations
    "jello-time": {"env": "BSR/MrJelloJump-v0", "env_kwargs": {"backend": "numba"}, "budget": 6000, "seeds": 3,
                   "scaled": {"popsize": 20, "batch_size": 1},
                   "runs": [("cmaes", "popsize", [80, 320], {}),
                            ("sphc", "batch_size", [4, 16], {"initial": 1000, "population": 100})]},
    "rex": {"env": "BSR/RexWalk-v0", "env_kwargs": {}, "budget": 2000, "seeds": 2,
            "runs": [("cmaes", "popsize", [17, 68, 272], {}),
                     ("sphc", "batch_size", [1, 16, 64], {"initial": 200, "population": 20})]},
}


def run(study: dict, optimizer: str, key: str, value: int, extra: dict, seed: int, out: Path, report: bool):
    """The best fitness of one run (its folder's, if finished; else run or resumed there)."""
    budget = study["budget"] * value // study["scaled"][key] if "scaled" in study else study["budget"]
    folder = out / f"{optimizer}-{key}{value}-budget{budget}-seed{seed}"
    status = RunFolder(folder).status() if (folder / "status.json").is_file() else {}
    if status.get("finished"):
        return RunFolder(folder).best()["fitness"]
    if report:
        return None
    result = optimizers.optimize(study["env"], optimizer, budget=budget, seed=seed, workers=1,
                                 env_kwargs=study["env_kwargs"], out=folder, resume=folder.exists(),
                                 checkpoint_every=200, **{key: value}, **extra)
    return result.best_fitness


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=list(STUDIES), nargs="+", default=list(STUDIES))
    parser.add_argument("--out", default="runs/batch-study", help="run folders go here")
    parser.add_argument("--report", action="store_true", help="print what the run folders hold, run nothing")
    parser.add_argument("--json", help="also write the table here")
    args = parser.parse_args()
    table = {}
    for name in args.only:
        study = STUDIES[name]
        budget = (f"{study['budget']} evaluations x batch / default batch (as many steps as the default)"
                  if "scaled" in study else f"{study['budget']} evaluations")
        print(f"{name}: {study['env']}, {budget}, best fitness over {study['seeds']} seeds (median [min, max])",
              flush=True)
        for optimizer, key, values, extra in study["runs"]:
            for value in values:
                best = [run(study, optimizer, key, value, extra, seed, Path(args.out) / name, args.report)
                        for seed in range(study["seeds"])]
                done = [b for b in best if b is not None]
                table[f"{name} {optimizer} {key}={value}"] = done
                shown = (f"{np.median(done):.4f} [{min(done):.4f}, {max(done):.4f}]" if done else "not run")
                print(f"  {optimizer:6s} {key}={value:<5d} {shown}  ({len(done)} of {study['seeds']} seeds)", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=1))


if __name__ == "__main__":
    main()
