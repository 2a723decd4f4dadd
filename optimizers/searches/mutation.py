"""Structure-aware mutation: the paper's operators, chosen by the genome's type.

- Mass-spring genomes: Table 1's six operators with its probabilities.
- Time-based articulated genomes (rules of angles and a time constant): creep every parameter of
  one random rule, and with probability 1/5 also re-randomize one random rule (paper §2.1).
- Sensor BSR genomes: either (4/5) creep every parameter of one random rule, or (1/5) replace a
  rule that never fired with a new one made by the relevance heuristic (paper §2.2): its stimulus
  contains a point of the parent's sense trajectory and reaches along the path's local direction.
  Sensor-affine genomes the same, their gains crept with the rest of a rule, and a new rule's gains
  zero: it starts as the paper's constant rule.
- The foot-placement walker's gains (no rules) and a bare Box (no genome): Gaussian creep of every entry.

Creep adds Gaussian noise of standard deviation ``creep`` (in the [-1, 1] units of the vector) and
clips; randomizing draws uniformly, which is log-uniform for time constants since those are
stored as logarithms.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from bsr_gym.controllers.foot_placement import FootPlacementGenome
from bsr_gym.controllers.genome import Genome, ParamKind
from bsr_gym.controllers.mass_spring_bsr import MassSpringGenome
from bsr_gym.controllers.sensor_bsr import MIN_WIDTH, SensorBSRGenome
from bsr_gym.registry import Registry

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

Mutation = Callable[..., np.ndarray]  # (x, genome, rng, creep, info) -> child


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


def mass_spring_mutation(x: np.ndarray, genome: Genome, rng: np.random.Generator, creep: float, info=None) -> np.ndarray:
    child = x.copy()
    operator = rng.choice(len(TABLE_1), p=[row[0] for row in TABLE_1])
    table_operator(child, genome, rng, creep, int(operator))
    return child


def rule_mutation(x: np.ndarray, genome: Genome, rng: np.random.Generator, creep: float, info=None) -> np.ndarray:
    child = x.copy()
    rules = genome.rules
    _change(child, np.arange(child.size)[rules[rng.integers(len(rules))]], "creep", rng, creep)
    if rng.random() < RULE_RESET_PROBABILITY:
        _change(child, np.arange(child.size)[rules[rng.integers(len(rules))]], "randomize", rng, creep)
    return child


def gaussian_mutation(x: np.ndarray, genome: Genome | None, rng: np.random.Generator, creep: float, info=None) -> np.ndarray:
    return np.clip(x + rng.normal(0.0, creep, x.shape), -1.0, 1.0)


def relevance_rule(x: np.ndarray, genome: SensorBSRGenome, rng: np.random.Generator, info: dict | None) -> int:
    """Replace one rule of ``x`` (in place) by the relevance heuristic; returns its index.

    The replaced rule is one that never fired in the parent's motion (so the motion is unchanged
    until the new stimulus is reached), when there is one. The new hyperrectangle spans from a
    random point s of the parent's recorded sense path to s + l d, with d the path's local
    direction and l in [0.5, 2], plus a margin of 0.02-0.15 per sense; it is shrunk until it is
    the most specific stimulus containing s, so arbitration picks it there: it is certain to fire.
    Without a recorded path (``info["senses"]``) the stimulus is drawn uniformly at random.
    """
    fired = set(np.flatnonzero(fired_rules(info, genome.n_rules)).tolist())
    candidates = [r for r in range(genome.n_rules) if r not in fired] or list(range(genome.n_rules))
    rule = int(candidates[rng.integers(len(candidates))])
    low_slice, high_slice = genome.stimulus_slices(rule)
    genome.new_response(x, rule, rng)  # a random posture (and, sensor-affine, zero gains)
    path = sense_path(info, genome.n_senses)
    if len(path) == 0:
        x[low_slice], x[high_slice] = rng.uniform(-1, 1, genome.n_senses), rng.uniform(-1, 1, genome.n_senses)
        return rule
    t = int(rng.integers(len(path)))
    point = path[t]
    direction = path[min(t + 1, len(path) - 1)] - path[max(t - 1, 0)]
    reach, margin = rng.uniform(0.5, 2.0), rng.uniform(0.02, 0.15, genome.n_senses)
    others = [r for r in range(genome.n_rules) if r != rule]
    for _ in range(60):  # halve until most specific (a box of margin ~1e-18 would surely be)
        end = point + reach * direction
        low = np.clip(np.minimum(point, end) - margin, -1.0, 1.0)
        high = np.clip(np.maximum(point, end) + margin, -1.0, 1.0)
        volume = np.log(np.maximum(high - low, MIN_WIDTH)).sum()
        if all(not _contains(x, genome, r, point) or _log_volume(x, genome, r) > volume for r in others):
            break
        reach, margin = reach / 2, margin / 2
    x[low_slice], x[high_slice] = low, high
    return rule


def _motion_records(info: dict | None) -> dict:
    """The records of a motion in an env's info: its own, or (an env with scenarios) every scenario's."""
    return (info or {}).get("scenarios", info or {})


def fired_rules(info: dict | None, n_rules: int) -> np.ndarray:
    """(n_rules,) bool: the rules chosen at least once in the motion (in any of its scenarios)."""
    fired = _motion_records(info).get("rules_fired")
    if fired is None:
        return np.zeros(n_rules, bool)
    return np.asarray(fired, bool).reshape(-1, n_rules).any(axis=0)


def sense_path(info: dict | None, n_senses: int) -> np.ndarray:
    """(n, S) the recorded sense points of the motion (every scenario's, one after another), without
    the rows that only pad the info to a fixed shape."""
    records = _motion_records(info)
    if "senses" not in records:
        return np.empty((0, n_senses))
    senses = np.asarray(records["senses"], float).reshape(-1, *np.shape(records["senses"])[-2:])
    counts = np.atleast_1d(records.get("senses_recorded", senses.shape[1]))
    return np.concatenate([rows[:int(n)] for rows, n in zip(senses, counts)])


def _contains(x: np.ndarray, genome: SensorBSRGenome, rule: int, point: np.ndarray) -> bool:
    a, b = (x[s] for s in genome.stimulus_slices(rule))
    return bool(((point >= np.minimum(a, b)) & (point <= np.maximum(a, b))).all())


def _log_volume(x: np.ndarray, genome: SensorBSRGenome, rule: int) -> float:
    a, b = (x[s] for s in genome.stimulus_slices(rule))
    return float(np.log(np.maximum(np.abs(b - a), MIN_WIDTH)).sum())


def sensor_mutation(x: np.ndarray, genome: SensorBSRGenome, rng: np.random.Generator, creep: float, info=None) -> np.ndarray:
    child = x.copy()
    if rng.random() < RULE_RESET_PROBABILITY:
        relevance_rule(child, genome, rng, info)
    else:
        rules = genome.rules
        _change(child, np.arange(child.size)[rules[rng.integers(len(rules))]], "creep", rng, creep)
    return child


# Genome type -> its mutation; looked up along the class hierarchy, rule mutation by default.
MUTATIONS = Registry("mutation", {MassSpringGenome: mass_spring_mutation, SensorBSRGenome: sensor_mutation,
                                   FootPlacementGenome: gaussian_mutation, Genome: rule_mutation})  # genome class -> the paper's mutation of it
# genomes whose mutation reads the parent's motion: the driver asks the env to record senses
NEEDS_INFOS = (SensorBSRGenome,)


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
        self.needs_infos = isinstance(genome, NEEDS_INFOS)
        # sensor genomes: rounds of relevance mutation that enrich an initial population (§2.2)
        self.enrich_rounds = 4 if isinstance(genome, SensorBSRGenome) else 0

    def __call__(self, x: np.ndarray, info: dict | None = None) -> np.ndarray:
        """A mutant of ``x``; ``info`` is the env's info of x's evaluation (for sensor genomes)."""
        return self._mutate(np.asarray(x, float), self.genome, self.rng, self.creep, info)

    def relevant(self, x: np.ndarray, info: dict | None) -> np.ndarray:
        """``x`` with one rule replaced by the relevance heuristic (sensor genomes only)."""
        child = np.array(x, float)
        relevance_rule(child, self.genome, self.rng, info)
        return child
