"""Optimizers for bsr-gym envs behind one ask/tell interface (docs/optimizers.md)."""
from optimizers import annealing, cmaes, hill_climbing, population, random_search  # noqa: F401  (register)
from optimizers.base import ENTRY_POINT_GROUP, Optimizer, available, make, register
from optimizers.driver import Result, load_history, optimize

__all__ = ["ENTRY_POINT_GROUP", "Optimizer", "Result", "available", "load_history", "make", "optimize", "register"]
