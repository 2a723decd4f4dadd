"""The ask/tell protocol every optimizer follows, and the registry that finds them by name.

    opt = optimizers.make("sphc", env.unwrapped.genome, seed=0)
    while not done:
        x = opt.ask(opt.batch_size)         # (n, D) in [-1, 1], 1 <= n <= what was asked
        opt.tell(x, fitness_of(x), infos)   # optimizers MAXIMIZE fitness

External packages add optimizers through the entry-point group ``bsr_gym.optimizers``; each entry
point names an :class:`Optimizer` subclass and its name is the registry name.
"""
from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from importlib.metadata import entry_points
from typing import Any, ClassVar, Sequence

import gymnasium as gym
import numpy as np

from bsr_gym.controllers.genome import Genome
from bsr_gym.envs.base import validate_vector
from bsr_gym.optimizers import saved_state
from bsr_gym.registry import Registry

ENTRY_POINT_GROUP = "bsr_gym.optimizers"


class Optimizer(ABC):
    """Maximizes fitness over the box [-1, 1]^D by ask/tell.

    ``problem`` is the env's :class:`Genome` (structure-aware searches use its layout) or just its
    action space ``Box`` (generic searches need nothing more). ``budget`` is the number of
    evaluations the driver will spend, for optimizers whose schedule depends on it.
    ``batch_size`` is how many candidates the driver asks for at once; it is a property of the
    optimizer, never of the number of workers, so a seed gives the same run on any machine.
    ``x0``, for searches that take it, is a controller to start from (a warm start): see
    :meth:`starting`; pycma's CMA-ES centres its first distribution on it.
    """

    name: ClassVar[str] = ""
    batch_size: int = 1
    # the driver checkpoints a run with the optimizer's state as data (state_dict); a resume makes the
    # optimizer anew from the run's configuration and loads that state into it (load_state_dict)
    supports_checkpoint = True
    # checkpointed without its state, as it is deterministic in its seed and the fitness it is told: a
    # resume makes it anew and replays the run's history into it (its tell() gets infos with only "steps")
    resumes_by_replay = False
    needs_infos = False  # True: tell() needs the envs' motion records (the driver asks envs for them)

    def __init__(self, problem: Genome | gym.spaces.Box, seed: int = 0, budget: int | None = None,
                 x0: Sequence[float] | np.ndarray | None = None) -> None:
        if isinstance(problem, Genome):
            self.genome: Genome | None = problem
            self.dim = problem.size
        elif isinstance(problem, gym.spaces.Box) and len(problem.shape) == 1:
            self.genome, self.dim = None, int(problem.shape[0])
        else:
            raise TypeError(f"{self.name}: expected a Genome or a 1-D gymnasium Box, got {type(problem).__name__}")
        self.seed, self.budget = int(seed), budget
        self.rng = np.random.default_rng(self.seed)
        self.best_x: np.ndarray | None = None
        self.best_fitness = -np.inf
        self.evaluations = 0
        # checked as an env checks an action: the right shape, finite, clipped to the box
        self.x0 = None if x0 is None else validate_vector(x0, self.dim, self.name, what="x0")
        self._x0_pending = self.x0 is not None

    def random(self, n: int) -> np.ndarray:
        """n uniform random controllers (the paper's random initialization)."""
        return self.genome.sample(self.rng, n) if self.genome is not None else self.rng.uniform(-1, 1, (n, self.dim))

    def starting(self, n: int) -> np.ndarray:
        """n controllers to start the search from: ``x0`` first (once, if given), then random ones."""
        x = self.random(n)
        if self._x0_pending and n > 0:
            x[0], self._x0_pending = self.x0, False
        return x

    @abstractmethod
    def ask(self, n: int) -> np.ndarray:
        """Up to n (at least one) candidates to evaluate, as an (m, D) array in [-1, 1].

        A generational optimizer returns at most the rest of its current generation: it cannot
        sample the next one before this one is told (CMA-ES's step-size rule needs the generation
        whole). Callers evaluate and tell what they got; asking ``batch_size`` always gets it all.
        """

    def tell(self, x: np.ndarray, fitness: Sequence[float], infos: Sequence[dict] | None = None) -> None:
        """Report the fitness (and env infos) of candidates returned by :meth:`ask`, in order."""
        x = np.asarray(x, float).reshape(-1, self.dim)
        fitness = np.asarray(fitness, float).reshape(-1)
        if len(fitness) != len(x):
            raise ValueError(f"{self.name}: {len(x)} candidates but {len(fitness)} fitness values")
        if not np.isfinite(fitness).all():
            raise ValueError(f"{self.name}: fitness values must be finite, got {fitness}")
        infos = list(infos) if infos is not None else [{}] * len(x)
        best = int(np.argmax(fitness))
        if fitness[best] > self.best_fitness:
            self.best_x, self.best_fitness = x[best].copy(), float(fitness[best])
        self.evaluations += len(x)
        self.update(x, fitness, infos)

    @abstractmethod
    def update(self, x: np.ndarray, fitness: np.ndarray, infos: list[dict]) -> None:
        """Learn from a told batch (validated; best-so-far already updated)."""

    def state_dict(self) -> dict:
        """The search's state as data, for a checkpoint: every attribute but the genome and functions,
        which the constructor makes again (``optimizers/saved_state.py`` says what data is). An
        attribute that is not data (a library's object) raises ``saved_state.NotData``: override
        this and :meth:`load_state_dict`, or set ``resumes_by_replay``; a run goes on without
        checkpoints otherwise."""
        return saved_state.state_of(self, skip=_made_by_the_constructor)

    def load_state_dict(self, state: dict) -> None:
        """Bring this optimizer, just made with the run's arguments, to ``state`` (:meth:`state_dict`
        read back from a checkpoint): its random generators set in place, its data replaced."""
        saved_state.restore(self, state)

    def close(self) -> None:
        """Release resources (threads, files). Optimizers that hold none need not override."""


def _made_by_the_constructor(value: Any) -> bool:
    return isinstance(value, (Genome, gym.Space)) or callable(value)


_REGISTRY = Registry("optimizer")


def register(cls: type[Optimizer]) -> type[Optimizer]:
    """Class decorator adding an optimizer under ``cls.name``; a taken name is refused."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no registry name")
    if cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls:
        raise ValueError(f"an optimizer named {cls.name!r} is already registered ({_REGISTRY[cls.name].__module__})")
    _REGISTRY[cls.name] = cls
    return cls


class PluginWarning(RuntimeWarning):
    """An installed optimizer plug-in that cannot be used; it is skipped and the others still load."""


_SKIPPED: dict[str, str] = {}  # entry point name -> why it was skipped (warned once per process)


def _load_entry_points() -> None:
    for point in entry_points(group=ENTRY_POINT_GROUP):
        if point.name in _REGISTRY or point.name in _SKIPPED:
            continue
        try:
            cls = point.load()
            if not (isinstance(cls, type) and issubclass(cls, Optimizer)):
                raise ValueError(f"it loads {cls!r}, not an Optimizer subclass")
            if getattr(cls, "name", None) != point.name:
                raise ValueError(f"it loads {cls.__qualname__}, whose name is {getattr(cls, 'name', None)!r}: an entry "
                                 "point's name must be its class's name")
            register(cls)
        except Exception as error:  # a plug-in's import can raise anything; one broken plug-in must not stop the rest
            _SKIPPED[point.name] = f"{type(error).__name__}: {error}" if not isinstance(error, ValueError) else str(error)
            warnings.warn(f"optimizer plug-in {point.name!r} ({point.value}) skipped: {_SKIPPED[point.name]}",
                          PluginWarning, stacklevel=3)


def skipped_plugins() -> dict[str, str]:
    """The installed plug-ins that could not be loaded, and why (after :func:`available`)."""
    return dict(_SKIPPED)


def registered() -> dict[str, type[Optimizer]]:
    """The registry as it stands (without loading plug-ins): name -> class."""
    return dict(_REGISTRY)


def available() -> list[str]:
    """Every registered optimizer name, ours and those of installed plug-ins."""
    _load_entry_points()
    return sorted(_REGISTRY)


# optimizers that come with an extra of the package, when it is not installed
NEEDS_EXTRA = {"ppo": "rl", "sac": "rl", "td3": "rl"}


def check_name(name: str) -> None:
    """A ValueError for a name no registered optimizer has, naming the extra that brings it if one does."""
    names = available()
    if name in names:
        return
    if name in NEEDS_EXTRA:
        raise ValueError(f"optimizer {name!r} needs the {NEEDS_EXTRA[name]} extra: pip install 'bsr-gym[{NEEDS_EXTRA[name]}]'")
    raise ValueError(f"unknown optimizer {name!r}; available: {', '.join(names)}")


def make(name: str, problem: Genome | gym.spaces.Box, seed: int = 0, budget: int | None = None, **hp: Any) -> Optimizer:
    """A new optimizer by registry name; unknown names and hyperparameters raise ValueError."""
    check_name(name)
    try:
        optimizer = _REGISTRY[name](problem, seed=seed, budget=budget, **hp)
    except TypeError as error:
        raise ValueError(f"optimizer {name!r}: {error}") from None
    size = optimizer.batch_size
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
        raise ValueError(f"optimizer {name!r}: batch_size must be a positive integer, got {size!r}")
    return optimizer
