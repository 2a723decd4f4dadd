"""The benchmark report, computed from records alone (so bit for bit the same for the same runs).

- **Fixed budget**: per task, each optimizer's best fitness at budgets of 1/16, 1/8, 1/4, 1/2
  and all of the task's budget (evaluations, or simulation steps): the median over seeds and its range.
- **Normalized score** at a budget: ``(median - random) / (best - random)``, where ``random`` is
  random search's median at the same budget and ``best`` the best reference's median at the
  task's full budget: 0 is random search, 1 the best reference, above 1 better than every one.
- **Fixed target** (runtime ECDFs, as COCO draws them): for every task, seed and target, the
  evaluations (or steps) a run took to reach the target, divided by the task's budget; the ECDF over all of
  them is the share of (task, target, seed) reached within each fraction of the budget.
- **Held out**: on a task with a held-out set, each run's best controller played there (the share
  survived and the mean fitness, medians over seeds).
- **Leaderboard**: optimizers by their mean normalized score at the full budget over the tasks,
  with the share of targets reached.
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from bsr_gym.suites.records import Record
from bsr_gym.suites.suite import Suite

FRACTIONS = (16, 8, 4, 2, 1)  # budgets of the fixed-budget view: the task's budget divided by these
RANDOM = "random"
UNIT_LABEL = {"evaluations": "evaluations", "steps": "simulation steps"}


def _spent(suite: Suite) -> str:
    """What the suite's budgets count, for axis labels."""
    units = {task.unit for task in suite.tasks}
    return UNIT_LABEL[units.pop()] if len(units) == 1 else "budget spent"


def budgets(budget: int) -> list[int]:
    """The fixed-budget view's budgets of a task of ``budget`` (evaluations or simulation steps)."""
    return sorted({max(1, budget // k) for k in FRACTIONS})


def _finals(record: Record, task: str, budget: int) -> np.ndarray:
    return np.array([curve.best_at(budget) for _, curve in sorted(record.curves.get(task, {}).items())])


def fixed_budget(suite: Suite, records: dict[str, Record]) -> list[dict]:
    """Rows (task, optimizer, budget, unit, median, low, high, seeds)."""
    rows = []
    for task in suite.tasks:
        for name, record in records.items():
            for budget in budgets(task.budget):
                values = _finals(record, task.name, budget)
                if len(values):
                    rows.append({"task": task.name, "optimizer": name, "budget": budget, "unit": task.unit,
                                 "median": float(np.median(values)),
                                 "low": float(values.min()), "high": float(values.max()), "seeds": len(values)})
    return rows


def normalized_scores(suite: Suite, records: dict[str, Record], references: dict[str, Record]) -> dict[str, dict[str, float]]:
    """``scores[optimizer][task]`` at the task's full budget (NaN where no random search or no
    reference above it is recorded for the task)."""
    scores: dict[str, dict[str, float]] = {}
    for task in suite.tasks:
        random = references.get(RANDOM)
        finals = {name: _finals(ref, task.name, task.budget) for name, ref in references.items()}
        best = max((float(np.median(v)) for v in finals.values() if len(v)), default=math.nan)
        floor = _finals(random, task.name, task.budget) if random is not None else np.array([])
        zero = float(np.median(floor)) if len(floor) else math.nan
        for name, record in records.items():
            values = _finals(record, task.name, task.budget)
            span = best - zero
            score = (float(np.median(values)) - zero) / span if len(values) and span > 0 else math.nan
            scores.setdefault(name, {})[task.name] = score
    return scores


def runtimes(suite: Suite, record: Record) -> np.ndarray:
    """Every (task, seed, target)'s evaluations (or steps) to reach the target over the task's budget (inf: not reached)."""
    out = []
    for task in suite.tasks:
        for _, curve in sorted(record.curves.get(task.name, {}).items()):
            out += [curve.runtime(target) / task.budget for target in task.targets]
    return np.array(out, float)


def ecdf(values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Share of ``values`` at or below each point of ``grid``."""
    return np.array([float(np.mean(values <= x)) if len(values) else math.nan for x in grid])


def leaderboard(suite: Suite, records: dict[str, Record], references: dict[str, Record]) -> list[dict]:
    """Rows (rank, optimizer, score, targets_reached, tasks), best first."""
    scores = normalized_scores(suite, records, references)
    rows = []
    for name, record in records.items():
        per_task = [s for s in scores[name].values() if not math.isnan(s)]
        reached = runtimes(suite, record)
        rows.append({"optimizer": name, "score": float(np.mean(per_task)) if per_task else math.nan,
                     "targets_reached": float(np.mean(reached <= 1.0)) if len(reached) else math.nan,
                     "tasks": len(per_task)})
    rows.sort(key=lambda r: (-(r["score"] if not math.isnan(r["score"]) else -math.inf), r["optimizer"]))
    return [{"rank": k, **row} for k, row in enumerate(rows, start=1)]


def held_out(suite: Suite, records: dict[str, Record]) -> list[dict]:
    """Rows (task, optimizer, set, survived, fitness) of the tasks with a held-out set: the median
    over seeds of the share of the set the best controller survived, and of its mean fitness there."""
    rows = []
    for task in suite.tasks:
        if task.held_out is None:
            continue
        for name, record in records.items():
            results = [c.held_out for _, c in sorted(record.curves.get(task.name, {}).items()) if c.held_out is not None]
            if results:
                rows.append({"task": task.name, "optimizer": name, "set": task.held_out,
                             "survived": float(np.median([r[0] for r in results])),
                             "fitness": float(np.median([r[1] for r in results])), "seeds": len(results)})
    return rows


def _seeds(records: dict[str, Record]) -> list[int]:
    return sorted({seed for record in records.values() for seeds in record.curves.values() for seed in seeds})


def leaderboard_table(board: list[dict], mine: list[str] = ()) -> list[str]:
    """The leaderboard as the lines of a Markdown table (``mine``: the optimizers run here, marked)."""
    return ["| rank | optimizer | mean normalized score | targets reached | tasks |", "|---|---|---|---|---|",
            *(f"| {r['rank']} | `{r['optimizer']}`{' (run here)' if r['optimizer'] in mine else ''} | {_number(r['score'])} | "
              f"{_number(r['targets_reached'])} | {r['tasks']} |" for r in board)]


def held_out_table(rows: list[dict]) -> list[str]:
    """:func:`held_out`'s rows as the lines of a Markdown table."""
    return ["| task | set | optimizer | survived | fitness |", "|---|---|---|---|---|",
            *(f"| {r['task']} | {r['set']} | `{r['optimizer']}` | {r['survived']:.3f} | {r['fitness']:.3f} |" for r in rows)]


def _csv(rows: list[dict]) -> str:
    if not rows:
        return ""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: repr(v) if isinstance(v, float) else v for k, v in row.items()} for row in rows)
    return buffer.getvalue()


def _number(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value:.3f}"


def markdown(suite: Suite, records: dict[str, Record], mine: list[str], board: list[dict], table: list[dict],
             scores: dict[str, dict[str, float]], held: list[dict], plots: bool) -> str:
    """The one-page report, from the tables :func:`write_report` computed."""
    lines = [f"# bsr-bench report: suite {suite.label}", "",
             f"{suite.description}", "",
             f"Optimizers run here: {', '.join(f'`{n}`' for n in mine) or 'none'}; references: "
             f"{', '.join(f'`{n}`' for n in records if n not in mine) or 'none'}. "
             f"Seeds {', '.join(map(str, _seeds(records)))}; score 0 = random search, 1 = the best reference.", "",
             "## Leaderboard", "", *leaderboard_table(board, mine)]
    lines += ["", "## Per task, at the full budget", "",
              "| task | env | budget | " + " | ".join(f"`{n}`" for n in records) + " |", "|---|---|---|" + "---|" * len(records)]
    for task in suite.tasks:
        cells = []
        for name in records:
            final = [r for r in table if r["task"] == task.name and r["optimizer"] == name and r["budget"] == task.budget]
            cells.append("" if not final else f"{final[0]['median']:.3f} [{final[0]['low']:.3f}, {final[0]['high']:.3f}] "
                         f"({_number(scores[name][task.name])})")
        env = f"`{task.env}`" + ("" if task.agent_env is None else f" (SB3 agents: `{task.agent_env}`)")
        budget = f"{task.budget}" + ("" if task.unit == "evaluations" else " steps")
        lines.append(f"| {task.name} | {env} | {budget} | " + " | ".join(cells) + " |")
    lines += ["", "Each cell: median best fitness [lowest, highest over seeds] (normalized score).", ""]
    if held:
        lines += ["## Held out", "", "Each run's best controller played on a held-out set of pushes and starts it was never "
                  "searched on (`bsr_gym.robustness`): the median over seeds of the share it survived and of its mean "
                  "fitness there.", "", *held_out_table(held), ""]
    if plots:
        lines += ["![runtime ECDF](ecdf.png)", "", f"![best fitness against {_spent(suite)}](curves.png)", ""]
    lines += ["The numbers are in `fixed_budget.csv` and `leaderboard.csv` beside this file.", ""]
    return "\n".join(lines)


def write_report(suite: Suite, records: dict[str, Record], references: dict[str, Record], mine: list[str],
                 folder: str | Path, plots: bool = True) -> Path:
    """report.md, leaderboard.csv/.md, fixed_budget.csv and (with matplotlib) ecdf.png and curves.png in ``folder``."""
    from bsr_gym.optimizers.run_folder import write_atomic

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if plots:
        try:
            _plots(suite, records, folder)
        except ImportError:
            plots = False
    board, table, held = leaderboard(suite, records, references), fixed_budget(suite, records), held_out(suite, records)
    write_atomic(folder / "fixed_budget.csv", _csv(table))
    if held:
        write_atomic(folder / "held_out.csv", _csv(held))
    write_atomic(folder / "leaderboard.csv", _csv(board))
    write_atomic(folder / "leaderboard.md", "\n".join(leaderboard_table(board, mine)) + "\n")
    scores = normalized_scores(suite, records, references)
    write_atomic(folder / "report.md", markdown(suite, records, mine, board, table, scores, held, plots))
    return folder / "report.md"


def _plots(suite: Suite, records: dict[str, Record], folder: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bsr_gym.optimizers.run_folder import write_via

    metadata = {"Software": None}  # the same bytes for the same runs, whatever matplotlib's version
    grid = np.logspace(-3, 0, 61)
    figure, axes = plt.subplots(figsize=(6, 4))
    for name, record in records.items():
        axes.step(grid, ecdf(runtimes(suite, record), grid), where="post", label=name)
    axes.set(xscale="log", xlabel=f"{_spent(suite)} / task budget", ylabel="share of (task, target, seed) reached",
             ylim=(0, 1), title=f"runtime ECDF, suite {suite.label}")
    axes.legend(fontsize=8)
    figure.tight_layout()
    write_via(folder / "ecdf.png", lambda path: figure.savefig(path, format="png", metadata=metadata))
    plt.close(figure)
    columns = min(3, len(suite.tasks))
    rows = math.ceil(len(suite.tasks) / columns)
    figure, grid_axes = plt.subplots(rows, columns, figsize=(4 * columns, 3 * rows), squeeze=False)
    for axes, task in zip(grid_axes.flat, suite.tasks):
        for name, record in records.items():
            x = np.array(budgets(task.budget))
            medians = [np.median(_finals(record, task.name, b)) if record.curves.get(task.name) else np.nan for b in x]
            axes.plot(x, medians, marker="o", label=name)
        axes.set(xscale="log", title=task.name, xlabel=UNIT_LABEL[task.unit], ylabel="median best fitness")
    for axes in list(grid_axes.flat)[len(suite.tasks):]:
        axes.axis("off")
    grid_axes.flat[0].legend(fontsize=7)
    figure.tight_layout()
    write_via(folder / "curves.png", lambda path: figure.savefig(path, format="png", metadata=metadata))
    plt.close(figure)
