"""Optimizers for bsr-gym envs behind one ask/tell interface (docs/optimizers.md)."""
from importlib.util import find_spec

from bsr_gym.optimizers.searches import annealing, cmaes, hill_climbing, population, random_search  # noqa: F401  (register)

if find_spec("stable_baselines3") is not None:  # the `rl` extra
    from bsr_gym.optimizers.agents import sb3  # noqa: F401
from bsr_gym.optimizers.base import ENTRY_POINT_GROUP, Optimizer, available, make, register
from bsr_gym.optimizers.driver import load_history, optimize
from bsr_gym.optimizers.result import Result
from bsr_gym.optimizers.run_folder import RunFolder

__all__ = ["ENTRY_POINT_GROUP", "Optimizer", "Result", "RunFolder", "available", "load_history", "make", "optimize", "register"]
