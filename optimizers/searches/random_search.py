"""Random search: the baseline every comparison needs."""
from __future__ import annotations

import numpy as np

from bsr_gym.optimizers.base import Optimizer, register


@register
class RandomSearch(Optimizer):
    """Uniform random controllers; the best one seen is the result.

    Hyperparameters: ``batch_size`` (1; any value gives the same sequence of candidates).
    """

    name = "random"

    def __init__(self, problem, seed=0, budget=None, batch_size: int = 1) -> None:
        super().__init__(problem, seed, budget)
        self.batch_size = int(batch_size)

    def ask(self, n: int) -> np.ndarray:
        return self.random(n)

    def update(self, x: np.ndarray, fitness: np.ndarray, infos: list[dict]) -> None:
        pass  # the base class keeps the best
