"""Stochastic population hill climbing (paper, Figures 2 and 9)."""
from __future__ import annotations

import bisect
from collections import deque

import numpy as np

from bsr_gym.optimizers.base import Optimizer, register
from bsr_gym.optimizers.searches.mutation import Mutator


@register
class PopulationHillClimbing(Optimizer):
    """Figure 2: the best ``population`` of ``initial`` random controllers, then steady state.

    Each step selects a controller by linear rank (the best is ``population`` times likelier than
    the worst), mutates it, inserts the mutant by rank and deletes the lowest-ranked controller.

    For sensor BSR genomes the initial population is then enriched, as in the paper's §2.2: four
    rounds in which every member is replaced by its relevance-heuristic mutant (a rule that is
    certain to fire), evaluated; ``enrich_rounds`` changes the number of rounds.

    Asking for n candidates returns n mutants of n independent selections from the population as
    it stands; ``tell`` inserts them in order. ``initial`` random controllers come first (a batch
    that straddles the end of initialization is topped up with more random ones).

    Hyperparameters: ``initial`` (1000), ``population`` (100), ``creep`` (0.1), ``batch_size`` (1),
    ``enrich_rounds`` (4 for sensor genomes, else 0), ``x0`` (a controller that joins the initial
    random ones, as the first).
    """

    name = "sphc"
    selection = "rank"

    def __init__(self, problem, seed=0, budget=None, initial: int = 1000, population: int = 100,
                 creep: float = 0.1, batch_size: int = 1, enrich_rounds: int | None = None, x0=None) -> None:
        super().__init__(problem, seed, budget, x0)
        if not 1 <= population <= initial:
            raise ValueError(f"{self.name} needs 1 <= population <= initial, got {population}, {initial}")
        self.initial, self.size = int(initial), int(population)
        self.batch_size = int(batch_size)
        self.mutate = Mutator(self.genome, self.rng, creep)
        self.needs_infos = self.mutate.needs_infos
        rounds = self.mutate.enrich_rounds if enrich_rounds is None else int(enrich_rounds)
        self.enrich_left = rounds * self.size
        self.asked = 0
        self.ranked: list[tuple[float, int, np.ndarray, dict]] = []  # (-fitness, arrival, x, info), best first
        self.pending: deque = deque()  # per asked candidate: the arrival id it replaces, or None

    def _select(self) -> tuple[np.ndarray, dict]:
        n = len(self.ranked)
        if self.selection == "rank":
            weights = np.arange(n, 0, -1, dtype=float)
            index = self.rng.choice(n, p=weights / weights.sum())
        else:
            index = self.rng.integers(n)
        return self.ranked[index][2], self.ranked[index][3]

    def ask(self, n: int) -> np.ndarray:
        initializing = self.asked < self.initial or not self.ranked
        self.asked += n
        if initializing:
            self.pending.extend([None] * n)
            return self.starting(n)
        batch = []
        for k in range(n):
            if self.enrich_left > 0:  # replace members in turn by their relevance mutants
                member = self.ranked[(self.enrich_left - 1) % len(self.ranked)]
                self.enrich_left -= 1
                batch.append(self.mutate.relevant(member[2], member[3]))
                self.pending.append(member[1])
            else:
                batch.append(self.mutate(*self._select()))
                self.pending.append(None)
        return np.array(batch)

    def update(self, x: np.ndarray, fitness: np.ndarray, infos: list[dict]) -> None:
        told = self.evaluations - len(x)
        for candidate, value, info in zip(x, fitness, infos):
            told += 1
            replaces = self.pending.popleft() if self.pending else None
            if replaces is not None:
                self.ranked = [e for e in self.ranked if e[1] != replaces]
            # ties rank after earlier arrivals: the arrival count keeps the order total
            bisect.insort(self.ranked, (-float(value), told, candidate.copy(), info), key=lambda e: e[:2])
            if told >= self.initial:  # initialization complete: keep the best `population`
                del self.ranked[self.size :]


@register
class RandomSelectionHillClimbing(PopulationHillClimbing):
    """Figure 9: ``population`` (100) random controllers, selection uniform at random.

    Otherwise as ``sphc``: mutant inserted by rank, the lowest deleted (and the same enrichment
    of sensor-BSR populations; ``x0`` is one of the initial ones).
    """

    name = "sphc-random"
    selection = "uniform"

    def __init__(self, problem, seed=0, budget=None, population: int = 100, creep: float = 0.1,
                 batch_size: int = 1, enrich_rounds: int | None = None, x0=None) -> None:
        super().__init__(problem, seed, budget, initial=population, population=population,
                         creep=creep, batch_size=batch_size, enrich_rounds=enrich_rounds, x0=x0)
