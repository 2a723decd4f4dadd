"""How long a bsr-bench suite takes, and how its cost grows with seeds and workers.

    python benchmarks/bench_bsr_bench.py [--suite quick] [--optimizer random] [--fraction 0.1]

Measured here, in one run: each task's cell (seed 0) at ``--fraction`` of its budget, timed in
this process once it is warm (each task played once before), gives its seconds per evaluation; from them, a cell's time at the full budget and
the suite's for 1 and 5 seeds on 1, 2 and 4 workers (cells are independent: the largest first on
the least loaded worker). Then the suite at ``--fraction`` of its budgets with 2 seeds is run
through ``bsr-gym bench-opt``'s runner on 1 and on 2 workers, and the measured ratio is printed
beside the model's. Everything is written into a temporary folder, removed at the end.
"""
from __future__ import annotations

import dataclasses
import heapq
import os
import sys
import tempfile
import time
from pathlib import Path

from bsr_gym.optimizers.base import check_name
from bsr_gym.suites import load_suite, run_suite
from bsr_gym.suites.run import Cell, run_cell
from bsr_gym.cli.common import OneLineParser


def makespan(costs: list[float], workers: int) -> float:
    """The wall time of independent jobs on ``workers``: the longest first, each to the least loaded."""
    loads = [0.0] * workers
    for cost in sorted(costs, reverse=True):
        heapq.heappush(loads, heapq.heappop(loads) + cost)
    return max(loads)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--suite", default="quick")
    parser.add_argument("--optimizer", default="random")
    parser.add_argument("--fraction", type=float, default=0.1, help="of each task's budget, for the measurements")
    args = parser.parse_args(argv)
    try:
        if not 0 < args.fraction <= 1:
            raise ValueError(f"--fraction must be in (0, 1], got {args.fraction}")
        check_name(args.optimizer)
        suite = load_suite(args.suite)
    except ValueError as error:
        print(f"bench_bsr_bench: {error}", file=sys.stderr)
        return 2
    small = dataclasses.replace(suite, tasks=tuple(dataclasses.replace(t, budget=max(2, round(t.budget * args.fraction)))
                                                   for t in suite.tasks), seeds=suite.seeds[:2])
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        print(f"suite {suite.label}, optimizer {args.optimizer}, {cores} cores; each cell at {args.fraction:g} of its budget")
        print(f"{'task':16s} {'ms/eval':>8s} {'cell at full budget, s':>23s}")
        per_eval = {}
        for task in small.tasks:  # warm: imports, the compiled engine's cache, each engine's first model
            run_cell(Cell(dataclasses.replace(task, budget=2), args.optimizer, small.seeds[0]), out / "warm-up")
        for task in small.tasks:
            started = time.perf_counter()
            run_cell(Cell(task, args.optimizer, small.seeds[0]), out / "timed")
            per_eval[task.name] = (time.perf_counter() - started) / task.budget
            full = suite.task(task.name).budget * per_eval[task.name]
            print(f"{task.name:16s} {1000 * per_eval[task.name]:8.2f} {full:23.1f}")
        full_cells = [suite.task(name).budget * cost for name, cost in per_eval.items()]
        for seeds in (1, len(suite.seeds)):
            walls = ", ".join(f"{w} workers {makespan(full_cells * seeds, w) / 60:.1f}" for w in (1, 2, 4))
            print(f"the whole suite, {seeds} seed(s), one optimizer (model), min: {walls}")
        small_cells = [t.budget * per_eval[t.name] for t in small.tasks] * len(small.seeds)
        measured = {}
        for workers in (1, 2):
            started = time.perf_counter()
            run_suite(small, [args.optimizer], out / f"workers-{workers}", workers=workers)
            measured[workers] = time.perf_counter() - started
        model = makespan(small_cells, 1) / makespan(small_cells, min(2, cores))
        print(f"the suite at {args.fraction:g} of its budgets, {len(small.seeds)} seeds: 1 worker {measured[1]:.1f} s, "
              f"2 workers {measured[2]:.1f} s; speed-up {measured[1] / measured[2]:.2f} measured, {model:.2f} modelled "
              "(the workers' start-up is not in the model)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
