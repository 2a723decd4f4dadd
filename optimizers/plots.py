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

from optimizers.driver import load_history

History = np.ndarray


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # headless
    import matplotlib.pyplot as plt

    return plt


def _as_history(run: History | str | os.PathLike) -> History:
    return run if isinstance(run, np.ndarray) else load_history(run)


@contextmanager
def _figure(path: str | os.PathLike, title: str, ylabel: str):
    """Axes to draw on; labelled, saved to ``path`` and closed on exit."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    yield ax
    ax.set(xlabel="evaluations", ylabel=ylabel, title=title)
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


def spread(groups: Mapping[str, Sequence[History | str]], path: str | os.PathLike, title: str = "") -> Path:
    """Figure 4: per optimizer, the median best-so-far over seeds with the min-max band."""
    with _figure(path, title, "best fitness so far") as ax:
        for label, runs in groups.items():
            histories = [_as_history(r) for r in runs]
            n = min(len(h) for h in histories)
            curves = np.array([h["best"][:n] for h in histories])
            x = np.arange(1, n + 1)
            (line,) = ax.plot(x, np.median(curves, axis=0), label=f"{label} (median of {len(curves)})")
            ax.fill_between(x, curves.min(axis=0), curves.max(axis=0), color=line.get_color(), alpha=0.2)
    return Path(path)


def evaluations(run: History | str, path: str | os.PathLike, title: str = "") -> Path:
    """Figures 10-12: a dot for every evaluation, with the best so far as a line."""
    h = _as_history(run)
    with _figure(path, title, "fitness") as ax:
        ax.scatter(h["index"] + 1, h["fitness"], s=2, alpha=0.5, label="evaluation")
        ax.plot(h["index"] + 1, h["best"], color="k", lw=1, label="best so far")
    return Path(path)
