"""Search a controller with an optimizer, then plot its learning curve.

    python examples/02_search_and_plot.py --out runs/jump-search [--optimizer cmaes] [--budget 2000]

``optimizers.optimize`` runs any registered optimizer (``optimizers.available()``) on any env for
a budget of evaluations, on all cores, and returns a ``Result``. Mr. Jello runs here on the
compiled mass-spring engine (``backend="numba"``: PyBullet's physics, 55-100x faster). ``--out``
is the run folder: history, best controller, checkpoints (a killed run resumes with
``resume=True``), and the plot this script draws.
"""
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402

from bsr_gym import optimizers  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="the run folder to write")
    parser.add_argument("--optimizer", default="cmaes", choices=optimizers.available())
    parser.add_argument("--budget", type=int, default=2000, help="evaluations")
    args = parser.parse_args()
    if args.budget < 1:
        parser.error(f"--budget must be at least 1, got {args.budget}")
    if Path(args.out).exists() and not Path(args.out).is_dir():
        parser.error(f"--out {args.out} is a file; give a folder")

    result = optimizers.optimize("BSR/MrJelloJump-v0", args.optimizer, budget=args.budget, seed=0,
                                 env_kwargs={"backend": "numba"}, out=args.out)
    print(f"{args.optimizer}: best fitness {result.best_fitness:.3f} after {len(result.history['fitness'])} evaluations")

    history = result.history  # columns: index, fitness, best (so far), elapsed, steps, cpu
    figure, axes = plt.subplots(figsize=(6, 3.5))
    axes.plot(history["index"], history["fitness"], ".", markersize=2, alpha=0.3, label="each evaluation")
    axes.plot(history["index"], history["best"], label="best so far")
    axes.set(xlabel="evaluations", ylabel="fitness", title=f"Mr. Jello's jump, {args.optimizer}")
    axes.legend()
    figure.tight_layout()
    figure.savefig(f"{args.out}/curve.png", dpi=100)
    print(f"wrote {args.out}/curve.png")


if __name__ == "__main__":  # optimize() starts worker processes that import this script again
    main()
