"""A (1+1) evolution strategy with the 1/5th success rule, as an external bsr-gym optimizer."""
import numpy as np

from bsr_gym.optimizers import Optimizer


class OnePlusOne(Optimizer):
    """Gaussian mutation of one parent; the step size grows after successes, shrinks after failures."""

    name = "one-plus-one"

    def __init__(self, problem, seed=0, budget=None, sigma: float = 0.2):
        super().__init__(problem, seed, budget)
        self.sigma, self.parent, self.parent_fitness = float(sigma), None, -np.inf

    def ask(self, n):
        if self.parent is None:
            return self.random(n)
        return np.clip(self.parent + self.rng.normal(0, self.sigma, (n, self.dim)), -1, 1)

    def update(self, x, fitness, infos):
        for candidate, value in zip(x, fitness):
            success = value >= self.parent_fitness
            if success:
                self.parent, self.parent_fitness = candidate.copy(), float(value)
            self.sigma *= np.exp(0.8 if success else -0.2)  # stationary at a 1/5 success rate
            self.sigma = float(np.clip(self.sigma, 1e-3, 1.0))
