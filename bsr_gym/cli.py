"""The ``bsr-gym`` command: list the envs, train a controller."""
from __future__ import annotations

import argparse
import os
import sys
import time

import gymnasium as gym


def _list(args: argparse.Namespace) -> int:
    import bsr_gym

    for env_id in bsr_gym.ENV_SPECS:
        env = gym.make(env_id)
        genome = env.unwrapped.genome
        print(f"{env_id:28s} {genome.describe()}")
        env.close()
    return 0


def _train(args: argparse.Namespace) -> int:
    import optimizers

    def report(opt, history) -> None:
        done = len(history)
        if done % args.report_every < opt.batch_size or done == args.budget:
            rate = done / max(history["elapsed"][-1], 1e-9)
            print(f"  {done:6d}/{args.budget} evaluations  best {history['best'][-1]:.4f}  {rate:.1f} eval/s", flush=True)

    print(f"{args.env}: {args.optimizer}, {args.budget} evaluations, seed {args.seed}, {args.workers} workers")
    start = time.perf_counter()
    result = optimizers.optimize(
        args.env, args.optimizer, budget=args.budget, seed=args.seed, workers=args.workers,
        callback=report, out=args.out, **_hyperparameters(args.hp),
    )
    print(f"best fitness {result.best_fitness:.4f} after {len(result.history)} evaluations "
          f"in {time.perf_counter() - start:.1f} s")
    if args.out:
        print(f"results written to {args.out}/ (config.json, history.csv, best.json)")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from optimizers import plots

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = {Path(run).name: run for run in args.runs}
    written = [plots.best_so_far(runs, out / "best_so_far.png")]
    written += [plots.evaluations(run, out / f"evaluations_{name}.png", title=name) for name, run in runs.items()]
    print("\n".join(map(str, written)))
    return 0


def _hyperparameters(pairs: list[str]) -> dict:
    """--hp KEY=VALUE pairs, values read as Python literals where they parse."""
    import ast

    parsed = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise SystemExit(f"bsr-gym train: --hp expects KEY=VALUE, got {pair!r}")
        try:
            parsed[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            parsed[key] = value
    return parsed


def build_parser() -> argparse.ArgumentParser:
    import bsr_gym
    import optimizers

    parser = argparse.ArgumentParser(prog="bsr-gym", description="Motion synthesis with BSR controllers.")
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("list", help="every env id with its parameter count").set_defaults(run=_list)
    train = commands.add_parser("train", help="search a controller for an env")
    train.add_argument("env", choices=list(bsr_gym.ENV_SPECS), metavar="ENV", help=f"one of {', '.join(bsr_gym.ENV_SPECS)}")
    train.add_argument("--optimizer", default="sphc-random", choices=optimizers.available())
    train.add_argument("--budget", type=int, default=1000, help="evaluations")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    train.add_argument("--out", default=None, help="folder for the run's results")
    train.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE",
                       help="an optimizer hyperparameter, e.g. --hp batch_size=8 (repeatable)")
    train.add_argument("--report-every", type=int, default=100, help="evaluations between progress lines")
    train.set_defaults(run=_train)
    plot = commands.add_parser("plot", help="learning-curve PNGs of run folders")
    plot.add_argument("runs", nargs="+", metavar="RUN", help="run folders written by train --out")
    plot.add_argument("--out", default=".", help="folder for the PNGs")
    plot.set_defaults(run=_plot)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
