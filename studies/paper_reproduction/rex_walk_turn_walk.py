"""Rex walks, turns 90 degrees, and walks again: three searches solved one after another.

    python studies/paper_reproduction/rex_walk_turn_walk.py [--budget 2000] [--optimizer cmaes] [--out runs/rex-wtw]

Each search starts where the controllers found before it left Rex (the ``prelude`` env keyword)
and is scored only on its own segment, as in the paper's Figure 14.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from bsr_gym import optimizers
from bsr_gym.cli.common import OneLineParser
def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=2000, help="evaluations per segment")
    parser.add_argument("--optimizer", default="cmaes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--out", default="runs/rex-walk-turn-walk")
    args = parser.parse_args()

    prelude, summary = [], []
    for segment, env_id in enumerate(["BSR/RexWalk-v0", "BSR/RexTurn-v0", "BSR/RexWalk-v0"]):
        result = optimizers.optimize(
            env_id, args.optimizer, budget=args.budget, seed=args.seed + segment, workers=args.workers,
            env_kwargs={"prelude": list(prelude)}, out=Path(args.out) / f"{segment}-{env_id.split('/')[1]}",
        )
        info = result.best_info
        print(f"segment {segment} {env_id}: fitness {result.best_fitness:.3f}  forward {info['forward']:.2f} m  "
              f"sideways {info['sideways']:.2f} m  turn {info['turn_deg']:.0f} deg  fell {bool(info['fell'])}")
        summary.append({"env_id": env_id, "fitness": result.best_fitness, "x": result.best_x.tolist(),
                        **{k: info[k] for k in ("forward", "sideways", "turn_deg", "fell")}})
        prelude.append(result.best_x)
    (Path(args.out) / "sequence.json").write_text(json.dumps(summary, indent=1))
    print(f"the three controllers, in order: {args.out}/sequence.json")


if __name__ == "__main__":
    main()
