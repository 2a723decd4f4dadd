"""Stochastic hill climbing (paper, Figure 7)."""
from __future__ import annotations

import numpy as np

from bsr_gym.optimizers.base import Optimizer, register
from bsr_gym.optimizers.searches.mutation import Mutator


@register
class StochasticHillClimbing(Optimizer):
    """One controller; each mutant replaces it when at least as fit.

    Accepting ties (the paper says "better") lets the search drift across fitness plateaus, which
    Mr. Jello's tasks have where nothing leaves the ground.

    Asking for n candidates at once returns n mutants of the current controller; ``tell`` then
    takes them in order, each compared with the controller current at that moment. With the
    default ``batch_size=1`` this is exactly Figure 7; larger batches keep workers busy at the
    price of mutants that do not build on each other within a batch.

    Hyperparameters: ``creep`` (0.1, std of creep in vector units), ``batch_size`` (1), ``x0``
    (a controller to start from instead of the first random one).
    """

    name = "shc"

    def __init__(self, problem, seed=0, budget=None, creep: float = 0.1, batch_size: int = 1, x0=None) -> None:
        super().__init__(problem, seed, budget, x0)
        self.mutate = Mutator(self.genome, self.rng, creep)
        self.batch_size = int(batch_size)
        self.current: np.ndarray | None = None
        self.current_fitness = -np.inf
        self.current_info: dict | None = None
        self.needs_infos = self.mutate.needs_infos

    def ask(self, n: int) -> np.ndarray:
        if self.current is None:
            return self.starting(n)  # initialization: the best of these becomes the controller
        return np.array([self.mutate(self.current, self.current_info) for _ in range(n)])

    def accept(self, new: float, old: float) -> bool:
        return new >= old

    def update(self, x: np.ndarray, fitness: np.ndarray, infos: list[dict]) -> None:
        for candidate, value, info in zip(x, fitness, infos):
            if self.current is None or self.accept(value, self.current_fitness):
                self.current, self.current_fitness, self.current_info = candidate.copy(), float(value), info
            self.after_evaluation()

    def after_evaluation(self) -> None:
        """Hook run once per told evaluation (the annealing schedule uses it)."""
