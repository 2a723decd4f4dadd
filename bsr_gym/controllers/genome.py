"""The layout of a controller's flat parameter vector, for structure-aware optimizers.

Every controller is searched as one vector in [-1, 1]^D. A :class:`Genome` says which entries
belong to which rule and what kind of quantity each entry encodes, and converts between the
vector and the readable controller (``decode`` / ``encode``). Uniform sampling of the vector is
the paper's randomization: uniform times and angles, log-uniform time constants (those are
stored as logarithms).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from enum import Enum
from typing import Any

import numpy as np


class ParamKind(str, Enum):
    """What one entry of the vector encodes."""

    TIME = "time"  # an interval midpoint or boundary, within the period
    REST_LENGTH = "rest_length"  # a spring's target rest length
    ANGLE = "angle"  # a joint's target Euler angle
    TIME_CONSTANT = "time_constant"  # log-scaled rate of approach to a rule's targets
    STIMULUS = "stimulus"  # one bound of a sensor rule's hyperrectangle, in normalized sense units
    GAIN = "gain"  # a sensor-affine rule's response to one sense, for one joint
    WEIGHT = "weight"  # a neural policy's weight or bias (bsr_gym.envs.policy_search)


class Genome(ABC):
    """Layout of a flat controller vector: per-entry kind and rule, and the codec.

    Subclasses fill ``kinds`` (one :class:`ParamKind` value per entry, a str array) and ``rule_of`` (the rule each
    entry belongs to) and implement :meth:`decode` and :meth:`encode`.
    """

    kinds: np.ndarray  # (D,) str, the ParamKind values
    rule_of: np.ndarray  # (D,) int

    @property
    def size(self) -> int:
        return len(self.kinds)

    @property
    def n_rules(self) -> int:
        return int(self.rule_of.max()) + 1

    def rule_slice(self, rule: int) -> slice:
        """The contiguous slice of the vector that holds one rule."""
        where = np.flatnonzero(self.rule_of == rule)
        if where.size == 0:
            raise ValueError(f"rule {rule} is not in 0..{self.n_rules - 1}")
        return slice(int(where[0]), int(where[-1]) + 1)

    @property
    def rules(self) -> list[slice]:
        return [self.rule_slice(r) for r in range(self.n_rules)]

    def indices(self, kind: ParamKind | str | None = None, rule: int | None = None) -> np.ndarray:
        """Indices of the entries of a kind and/or of a rule."""
        mask = np.ones(self.size, bool)
        if kind is not None:
            mask &= self.kinds == ParamKind(kind).value
        if rule is not None:
            mask &= self.rule_of == rule
        return np.flatnonzero(mask)

    def sample(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Uniform random vectors, (D,) or (n, D): the paper's random controllers."""
        shape = (self.size,) if n is None else (n, self.size)
        return rng.uniform(-1.0, 1.0, shape)

    @abstractmethod
    def decode(self, vector: np.ndarray) -> Any:
        """The readable controller (frozen dataclasses) for a vector in [-1, 1]^D."""

    @abstractmethod
    def encode(self, controller: Any) -> np.ndarray:
        """The vector that decodes to ``controller`` (inverse of :meth:`decode`)."""

    def describe(self) -> str:
        names, counts = np.unique(self.kinds, return_counts=True)
        counts = dict(zip(names.tolist(), counts.tolist()))
        return f"{type(self).__name__}: {self.size} parameters in {self.n_rules} rules {counts}"


def to_unit(value: np.ndarray, low: float | np.ndarray, high: float | np.ndarray) -> np.ndarray:
    """Map [low, high] onto [-1, 1] (the inverse of :func:`from_unit`)."""
    return 2.0 * (np.asarray(value, float) - low) / (high - low) - 1.0


def from_unit(unit: np.ndarray, low: float | np.ndarray, high: float | np.ndarray) -> np.ndarray:
    """Map [-1, 1] onto [low, high]."""
    return low + (np.asarray(unit, float) + 1.0) * 0.5 * (high - low)
