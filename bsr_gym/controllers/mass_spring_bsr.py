"""Time-based BSR controller for mass-spring characters (paper §3, Figure 6).

Each rule holds the midpoint ``t_mid`` of its time interval and a target rest length for every
spring. The intervals follow from the sorted midpoints: at any moment the active rule is the one
whose midpoint is nearest in phase (``t mod t_per``), i.e. interval boundaries lie halfway between
neighbouring midpoints. With ``t_per`` at least the episode length the motion is aperiodic (the
paper's choice for Mr. Jello); with a shorter period the script repeats and phase distance wraps.

Rest lengths do not jump to a rule's targets: each commanded rest length follows its target as a
first-order lag with the character's time constant tau,
``lambda[k] = lambda[k-1] + (1 - exp(-dt / tau)) * (target(k dt) - lambda[k-1])``, starting from the
natural lengths. Being a function of time only, the whole command sequence is computed before the
simulation runs, so the per-step loop only indexes it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bsr_gym.controllers.genome import Genome, ParamKind, from_unit, to_unit
from bsr_gym.controllers.schedule import first_order_lag


@dataclass(frozen=True)
class SpringRule:
    """One stimulus-response rule: an interval midpoint and target rest lengths."""

    t_mid: float  # s, within [0, t_per]
    rest_lengths: tuple[float, ...]  # m, one per spring


@dataclass(frozen=True)
class MassSpringBSR:
    """A bank of :class:`SpringRule` over a period ``t_per`` (seconds)."""

    rules: tuple[SpringRule, ...]
    t_per: float

    def active_rule(self, times: np.ndarray, periodic: bool) -> np.ndarray:
        """Index of the rule active at each time (nearest midpoint in phase; ties to the lower index)."""
        mids = np.array([r.t_mid for r in self.rules])
        phase = np.mod(np.asarray(times, float), self.t_per)
        distance = np.abs(phase[:, None] - mids[None, :])
        if periodic:
            distance = np.minimum(distance, self.t_per - distance)
        return np.argmin(distance, axis=1)

    def intervals(self) -> list[tuple[float, float]]:
        """Each rule's [begin, end) within the period, as the nearest-midpoint rule implies."""
        mids = np.array([r.t_mid for r in self.rules])
        order = np.argsort(mids, kind="stable")
        bounds = np.concatenate([[0.0], (mids[order][1:] + mids[order][:-1]) / 2, [self.t_per]])
        spans = [(0.0, 0.0)] * len(mids)
        for rank, rule in enumerate(order):
            spans[rule] = (float(bounds[rank]), float(bounds[rank + 1]))
        return spans

    def rest_length_commands(self, n_steps: int, dt: float, natural: np.ndarray, tau: float) -> np.ndarray:
        """The (n_steps, n_springs) rest lengths commanded during each physics step."""
        periodic = self.t_per < n_steps * dt
        active = self.active_rule(np.arange(n_steps) * dt, periodic)
        targets = np.array([r.rest_lengths for r in self.rules])
        return first_order_lag(active, targets, tau, natural, dt)


class MassSpringGenome(Genome):
    """Vector layout: per rule, ``[t_mid, rest_length_1, ..., rest_length_S]``.

    ``t_mid`` maps [-1, 1] onto [0, t_per]; each rest length onto
    ``natural * [1 - rest_range, 1 + rest_range]``. Any vector decodes to a valid controller:
    midpoints need no order (intervals follow from sorting them) and rest lengths are in range.
    """

    def __init__(self, n_rules: int, natural_lengths: np.ndarray, rest_range: float, t_per: float) -> None:
        if n_rules < 1 or not (0 < rest_range < 1) or t_per <= 0:
            raise ValueError(
                f"MassSpringGenome needs n_rules >= 1, 0 < rest_range < 1, t_per > 0; "
                f"got {n_rules}, {rest_range}, {t_per}"
            )
        self.natural = np.asarray(natural_lengths, float)
        self.rest_range, self.t_per = float(rest_range), float(t_per)
        per_rule = 1 + len(self.natural)
        self.kinds = np.array(([ParamKind.TIME.value] + [ParamKind.REST_LENGTH.value] * len(self.natural)) * n_rules)
        self.rule_of = np.repeat(np.arange(n_rules), per_rule)
        self._low, self._high = self.natural * (1 - rest_range), self.natural * (1 + rest_range)

    def decode_batch(self, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rules of controllers ``vectors`` (C, D) as arrays: midpoints (C, R) and target rest
        lengths (C, R, S), the numbers :meth:`decode` puts in its rules."""
        table = np.asarray(vectors, float).reshape(len(vectors), self.n_rules, -1)
        return from_unit(table[:, :, 0], 0.0, self.t_per), from_unit(table[:, :, 1:], self._low, self._high)

    def decode(self, vector: np.ndarray) -> MassSpringBSR:
        t_mid, rest = (values[0] for values in self.decode_batch(np.asarray(vector, float)[None]))
        rules = tuple(SpringRule(float(t), tuple(map(float, r))) for t, r in zip(t_mid, rest))
        return MassSpringBSR(rules, self.t_per)

    def encode(self, controller: MassSpringBSR) -> np.ndarray:
        if len(controller.rules) != self.n_rules:
            raise ValueError(f"expected {self.n_rules} rules, got {len(controller.rules)}")
        t_mid = np.array([r.t_mid for r in controller.rules])
        rest = np.array([r.rest_lengths for r in controller.rules])
        if rest.shape != (self.n_rules, len(self.natural)):
            raise ValueError(f"expected {len(self.natural)} rest lengths per rule, got shape {rest.shape}")
        table = np.column_stack([to_unit(t_mid, 0.0, self.t_per), to_unit(rest, self._low, self._high)])
        return table.ravel()
