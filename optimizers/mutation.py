"""Structure-aware mutation: the paper's operators, chosen by the genome's type.

- Mass-spring genomes: Table 1's six operators with its probabilities.
- Time-based articulated genomes (rules of angles and a time constant): creep every parameter of
  one random rule, and with probability 1/5 also re-randomize one random rule (paper §2.1).
- A bare Box (no genome): Gaussian creep of every entry.

Creep adds Gaussian noise of standard deviation ``creep`` (in the [-1, 1] units of the vector) and
clips; randomizing draws uniformly, which is log-uniform for time constants since those are
stored as logarithms.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from bsr_gym.controllers.genome import Genome, ParamKind
from bsr_gym.controllers.mass_spring_bsr import MassSpringGenome

# (probability, action, kind, scope): scope "one" is one entry of one rule, "rule" every entry
# of that kind in one rule. Paper, Table 1.
TABLE_1 = (
    (0.1, "creep", ParamKind.TIME, "one"),
    (0.2, "creep", ParamKind.REST_LENGTH, "one"),
    (0.2, "creep", ParamKind.REST_LENGTH, "rule"),
    (0.1, "randomize", ParamKind.TIME, "one"),
    (0.2, "randomize", ParamKind.REST_LENGTH, "one"),
    (0.2, "randomize", ParamKind.REST_LENGTH, "rule"),
)
RULE_RESET_PROBABILITY = 0.2  # paper §2.1

Mutation = Callable[[np.ndarray, Genome | None, np.random.Generator, float], np.ndarray]


def _change(x: np.ndarray, where: np.ndarray, action: str, rng: np.random.Generator, creep: float) -> None:
    if action == "creep":
        x[where] = np.clip(x[where] + rng.normal(0.0, creep, where.size), -1.0, 1.0)
    else:
        x[where] = rng.uniform(-1.0, 1.0, where.size)


def table_operator(x: np.ndarray, genome: Genome, rng: np.random.Generator, creep: float, operator: int) -> np.ndarray:
    """Apply one of Table 1's operators in place; returns the indices it changed."""
    _, action, kind, scope = TABLE_1[operator]
    where = genome.indices(kind, rule=int(rng.integers(genome.n_rules)))
    if scope == "one":
        where = where[[rng.integers(where.size)]]
    _change(x, where, action, rng, creep)
    return where


def mass_spring_mutation(x: np.ndarray, genome: Genome, rng: np.random.Generator, creep: float) -> np.ndarray:
    child = x.copy()
    operator = rng.choice(len(TABLE_1), p=[row[0] for row in TABLE_1])
    table_operator(child, genome, rng, creep, int(operator))
    return child


def rule_mutation(x: np.ndarray, genome: Genome, rng: np.random.Generator, creep: float) -> np.ndarray:
    child = x.copy()
    rules = genome.rules
    _change(child, np.arange(child.size)[rules[rng.integers(len(rules))]], "creep", rng, creep)
    if rng.random() < RULE_RESET_PROBABILITY:
        _change(child, np.arange(child.size)[rules[rng.integers(len(rules))]], "randomize", rng, creep)
    return child


def gaussian_mutation(x: np.ndarray, genome: Genome | None, rng: np.random.Generator, creep: float) -> np.ndarray:
    return np.clip(x + rng.normal(0.0, creep, x.shape), -1.0, 1.0)


# Genome type -> its mutation; looked up along the class hierarchy, rule mutation by default.
MUTATIONS: dict[type, Mutation] = {MassSpringGenome: mass_spring_mutation, Genome: rule_mutation}


def mutation_for(genome: Genome | None) -> Mutation:
    """The paper's mutation for this genome (Gaussian creep when there is no genome)."""
    if genome is None:
        return gaussian_mutation
    for cls in type(genome).__mro__:
        if cls in MUTATIONS:
            return MUTATIONS[cls]
    return gaussian_mutation


class Mutator:
    """Binds a genome's mutation to an optimizer's random generator."""

    def __init__(self, genome: Genome | None, rng: np.random.Generator, creep: float = 0.1) -> None:
        if not creep > 0:
            raise ValueError(f"creep must be > 0, got {creep}")
        self.genome, self.rng, self.creep = genome, rng, float(creep)
        self._mutate = mutation_for(genome)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self._mutate(np.asarray(x, float), self.genome, self.rng, self.creep)
