"""Polish a controller by CMA-ES from its own vector: how two shipped controllers were re-found
after the simulation's numerics became portable (README.md, "Polishing after the numerics change").

    python studies/paper_reproduction/polish.py rex-walk-again --out runs/polish-rex-walk-again
    python studies/paper_reproduction/polish.py laikago-walk --out runs/polish-laikago-walk

Starts from ``before_portable_numerics/NAME.json`` (the controller file as it shipped before),
on its env with the keywords it was found with (Rex's third walk: the walk and the turn before
it, as its ``prelude``): CMA-ES, sigma0 0.05, seed 0, 600 evaluations. Prints the best fitness,
which the shipped file records.
"""
from __future__ import annotations

import json
from pathlib import Path

from bsr_gym import optimizers
from bsr_gym.cli.common import OneLineParser

BEFORE = Path(__file__).resolve().parent / "before_portable_numerics"


def main() -> None:
    names = sorted(path.stem for path in BEFORE.glob("*.json"))
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", choices=names, help="the controller to polish")
    parser.add_argument("--out", type=Path, required=True, help="the run folder")
    parser.add_argument("--workers", type=int, default=None, help="evaluation processes (default: all cores)")
    args = parser.parse_args()
    before = json.loads((BEFORE / f"{args.name}.json").read_text())
    result = optimizers.optimize(before["env_id"], "cmaes", budget=600, seed=0, workers=args.workers,
                                 env_kwargs=before.get("env_kwargs", {}), out=args.out, x0=before["x"], sigma0=0.05)
    print(f"{args.name}: {before['fitness']!r} before, {result.best_fitness!r} polished (run folder {args.out})")


if __name__ == "__main__":
    main()
