"""Learning plots (matplotlib, the `viz` extra), after the paper's Figures 3, 4 and 10-12.

Each function takes histories (the structured arrays of :class:`optimizers.Result`, or run
folders) and writes a PNG.
"""
from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from bsr_gym.optimizers.driver import load_history

History = np.ndarray


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # headless
    import matplotlib.pyplot as plt

    return plt


def _as_history(run: History | str | os.PathLike) -> History:
    return run if isinstance(run, np.ndarray) else load_history(run)


def _x(history: History, per_evaluation: int | None) -> np.ndarray:
    """Evaluations, or evaluation-equivalents (simulation steps / steps of a full evaluation)."""
    return history["index"] + 1.0 if per_evaluation is None else history["steps"] / per_evaluation


def _xlabel(per_evaluation: int | None) -> str:
    if per_evaluation is None:
        return "evaluations"
    return f"evaluation-equivalents (simulation steps / {per_evaluation})"


@contextmanager
def _figure(path: str | os.PathLike, title: str, ylabel: str, xlabel: str = "evaluations"):
    """Axes to draw on; labelled, saved to ``path`` and closed on exit."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    yield ax
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def best_so_far(runs: Mapping[str, History | str], path: str | os.PathLike, title: str = "") -> Path:
    """Figure 3: best fitness so far against evaluations, one line per run."""
    with _figure(path, title, "best fitness so far") as ax:
        for label, run in runs.items():
            h = _as_history(run)
            ax.plot(h["index"] + 1, h["best"], label=label)
    return Path(path)


def best_until(history: History, along: np.ndarray, at: np.ndarray | float) -> np.ndarray:
    """The best fitness so far at each of ``at`` on the axis ``along`` (a column of ``history``: steps,
    seconds): that of the last row at or before it, nan before the first."""
    return np.r_[np.nan, history["best"]][np.searchsorted(along, at, side="right")]


def spread(groups: Mapping[str, Sequence[History | str]], path: str | os.PathLike, title: str = "",
           per_evaluation: int | None = None, wall_time: bool = False, cpu_time: bool = False,
           ylabel: str = "best fitness so far") -> Path:
    """Figure 4: per optimizer, the median best-so-far over seeds with the min-max band (``ylabel``:
    for histories whose ``best`` column is another curve of the run, read the same way).

    ``per_evaluation`` (simulation steps of one full evaluation) puts every run on the axis of
    simulation steps, in evaluation-equivalents, so per-step agents and searches share a plot;
    ``wall_time`` on the axis of seconds since the run began instead, ``cpu_time`` on the run's
    CPU seconds (history's ``cpu``: what a shared machine's other work does not inflate).
    """
    if wall_time and cpu_time:
        raise ValueError("spread: one time axis, wall_time or cpu_time")

    def x_of(h: History) -> np.ndarray:
        return h["elapsed"] if wall_time else h["cpu"] if cpu_time else _x(h, per_evaluation)

    xlabel = "wall time (s)" if wall_time else "CPU time (s)" if cpu_time else _xlabel(per_evaluation)
    with _figure(path, title, ylabel, xlabel) as ax:
        for label, runs in groups.items():
            histories = [_as_history(r) for r in runs]
            end = min(x_of(h)[-1] for h in histories)
            x = np.linspace(end / 200, end, 200)
            curves = np.array([best_until(h, x_of(h), x) for h in histories])
            (line,) = ax.plot(x, np.median(curves, axis=0), label=f"{label} (median of {len(curves)})")
            ax.fill_between(x, np.min(curves, axis=0), np.max(curves, axis=0), color=line.get_color(), alpha=0.2)
    return Path(path)


def evaluations(run: History | str, path: str | os.PathLike, title: str = "") -> Path:
    """Figures 10-12: a dot for every evaluation, with the best so far as a line."""
    h = _as_history(run)
    with _figure(path, title, "fitness") as ax:
        ax.scatter(h["index"] + 1, h["fitness"], s=2, alpha=0.5, label="evaluation")
        ax.plot(h["index"] + 1, h["best"], color="k", lw=1, label="best so far")
    return Path(path)
