"""Stochastic population hill climbing (paper, Figures 2 and 9)."""
from __future__ import annotations

import bisect

import numpy as np

from optimizers.base import Optimizer, register
from optimizers.mutation import Mutator


@register
class PopulationHillClimbing(Optimizer):
    """Figure 2: the best ``population`` of ``initial`` random controllers, then steady state.

    Each step selects a controller by linear rank (the best is ``population`` times likelier than
    the worst), mutates it, inserts the mutant by rank and deletes the lowest-ranked controller.

    Asking for n candidates returns n mutants of n independent selections from the population as
    it stands; ``tell`` inserts them in order. ``initial`` random controllers come first (a batch
    that straddles the end of initialization is topped up with more random ones).

    Hyperparameters: ``initial`` (1000), ``population`` (100), ``creep`` (0.1), ``batch_size`` (1).
    """

    name = "sphc"
    selection = "rank"

    def __init__(self, problem, seed=0, budget=None, initial: int = 1000, population: int = 100,
                 creep: float = 0.1, batch_size: int = 1) -> None:
        super().__init__(problem, seed, budget)
        if not 1 <= population <= initial:
            raise ValueError(f"{self.name} needs 1 <= population <= initial, got {population}, {initial}")
        self.initial, self.size = int(initial), int(population)
        self.batch_size = int(batch_size)
        self.mutate = Mutator(self.genome, self.rng, creep)
        self.asked = 0
        self.ranked: list[tuple[float, int, np.ndarray]] = []  # (-fitness, arrival, x), best first

    def _select(self) -> np.ndarray:
        n = len(self.ranked)
        if self.selection == "rank":
            weights = np.arange(n, 0, -1, dtype=float)
            index = self.rng.choice(n, p=weights / weights.sum())
        else:
            index = self.rng.integers(n)
        return self.ranked[index][2]

    def ask(self, n: int) -> np.ndarray:
        initializing = self.asked < self.initial or not self.ranked
        self.asked += n
        if initializing:
            return self.random(n)
        return np.array([self.mutate(self._select()) for _ in range(n)])

    def update(self, x: np.ndarray, fitness: np.ndarray, infos: list[dict]) -> None:
        told = self.evaluations - len(x)
        for candidate, value in zip(x, fitness):
            told += 1
            # ties rank after earlier arrivals: the arrival count keeps the order total
            bisect.insort(self.ranked, (-float(value), told, candidate.copy()), key=lambda e: e[:2])
            if told >= self.initial:  # initialization complete: keep the best `population`
                del self.ranked[self.size :]


@register
class RandomSelectionHillClimbing(PopulationHillClimbing):
    """Figure 9: ``population`` (100) random controllers, selection uniform at random.

    Otherwise as ``sphc``: mutant inserted by rank, the lowest deleted.
    """

    name = "sphc-random"
    selection = "uniform"

    def __init__(self, problem, seed=0, budget=None, population: int = 100, creep: float = 0.1,
                 batch_size: int = 1) -> None:
        super().__init__(problem, seed, budget, initial=population, population=population,
                         creep=creep, batch_size=batch_size)
