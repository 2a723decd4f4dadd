"""Plug in an optimizer of your own and race it against the built-in ones.

    python examples/03_plug_in_an_optimizer.py [--budget 600]

An optimizer is an ``Optimizer`` subclass with ``ask(n)`` (n candidates in [-1, 1]^D) and
``update(x, fitness, infos)`` (what they scored, in ask order); the base class keeps the best so
far, the evaluation count and ``self.rng``, the seeded generator every random draw must come
from, so a seed gives the same run on any number of workers. ``@optimizers.register`` adds it by
its ``name``; ``optimize()`` then runs it as it runs ``cmaes``. To ship it as a package instead,
name the class in an entry point of the group ``bsr_gym.optimizers`` (examples/plugin_optimizer/).
"""
import argparse

import numpy as np

from bsr_gym import optimizers


@optimizers.register
class OnePlusOne(optimizers.Optimizer):
    """A (1+1) evolution strategy: Gaussian mutation of one parent, the step size grown after a
    success and shrunk after a failure (the 1/5th success rule)."""

    name = "example-one-plus-one"

    def __init__(self, problem, seed: int = 0, budget: int | None = None, sigma: float = 0.2):
        super().__init__(problem, seed, budget)
        self.sigma, self.parent, self.parent_fitness = float(sigma), None, -np.inf

    def ask(self, n: int) -> np.ndarray:
        if self.parent is None:
            return self.random(n)  # uniform in the action space, from self.rng
        return np.clip(self.parent + self.rng.normal(0.0, self.sigma, (n, self.dim)), -1.0, 1.0)

    def update(self, x: np.ndarray, fitness: np.ndarray, infos: list[dict]) -> None:
        for candidate, value in zip(x, fitness):
            success = value >= self.parent_fitness
            if success:
                self.parent, self.parent_fitness = candidate.copy(), float(value)
            self.sigma = float(np.clip(self.sigma * np.exp(0.8 if success else -0.2), 1e-3, 1.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=600, help="evaluations per optimizer")
    args = parser.parse_args()
    if args.budget < 1:
        parser.error(f"--budget must be at least 1, got {args.budget}")
    env_kwargs = {"backend": "numba"}  # Mr. Jello on the compiled engine: milliseconds an evaluation,
    for name in ("example-one-plus-one", "random", "shc", "cmaes"):  # so one process beats starting workers
        result = optimizers.optimize("BSR/MrJelloJump-v0", name, budget=args.budget, seed=0, env_kwargs=env_kwargs,
                                     workers=1)
        print(f"{name:>22}: best fitness {result.best_fitness:.4f}")


if __name__ == "__main__":
    main()
