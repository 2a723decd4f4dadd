"""Simulated annealing (paper, Figure 8)."""
from __future__ import annotations

import numpy as np

from bsr_gym.optimizers.base import register
from bsr_gym.optimizers.searches.hill_climbing import StochasticHillClimbing


@register
class SimulatedAnnealing(StochasticHillClimbing):
    """Hill climbing that keeps a worse mutant with probability exp(-dE / T).

    A worse mutant (fitness lower by dE > 0) is undone with probability 1 - exp(-dE / T), as in
    Figure 8. T cools geometrically per evaluation from ``t_init`` to ``t_final`` over the run's
    budget (``anneal_evaluations`` when the driver gives none). Temperatures are in units of
    fitness: the defaults (0.02 -> 0.0002) suit fitness measured in metres, where a 2 cm loss is
    accepted with probability 1/e at the start and almost never at the end.

    Batches behave as for ``shc``. Hyperparameters: ``t_init``, ``t_final``,
    ``anneal_evaluations`` (50,000), ``creep``, ``batch_size``, ``x0``.
    """

    name = "sa"

    def __init__(self, problem, seed=0, budget=None, t_init: float = 0.02, t_final: float = 2e-4,
                 anneal_evaluations: int = 50_000, creep: float = 0.1, batch_size: int = 1, x0=None) -> None:
        super().__init__(problem, seed, budget, creep=creep, batch_size=batch_size, x0=x0)
        if not (t_init > 0 and 0 < t_final <= t_init):
            raise ValueError(f"sa needs t_init >= t_final > 0, got t_init={t_init}, t_final={t_final}")
        length = budget or anneal_evaluations
        self.temperature = float(t_init)
        self.cooling = (t_final / t_init) ** (1.0 / max(length - 1, 1))

    def accept(self, new: float, old: float) -> bool:
        return new >= old or self.rng.random() < np.exp(-(old - new) / self.temperature)

    def after_evaluation(self) -> None:
        self.temperature *= self.cooling
