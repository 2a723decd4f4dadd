"""Time-based BSR controller for articulated figures (paper §2.1, Figure 1).

C rules share a period ``t_per`` that repeats to fill the episode. Rule 0 starts the period at
time 0; every other rule holds the time ``t_begin`` at which it takes over, so the C - 1 free
boundaries always partition [0, t_per) whatever their order: the active rule at phase t is the
one with the latest ``t_begin <= t``. A rule's response is a target Euler angle (theta, psi) for
every joint and a time constant tau: while the rule is active, each commanded angle approaches
its target as a first-order lag with time constant tau, and the joints' PD controllers track
the commanded angles. Being a function of time only, the command sequence is computed before
the simulation starts.

Parameters: C - 1 boundaries + C x (2(N - 1) angles + 1 tau) = 2CN - 1 (87 for Rex, C = 4).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bsr_gym.controllers.genome import Genome, ParamKind, from_unit, to_unit
from bsr_gym.controllers.schedule import first_order_lag


@dataclass(frozen=True)
class AngleRule:
    """One rule: when it takes over, the joint targets and how fast they are approached."""

    t_begin: float  # s within the period; rule 0's is always 0
    angles: tuple[float, ...]  # rad: theta_1, psi_1, theta_2, psi_2, ...
    tau: float  # s


@dataclass(frozen=True)
class TimeBSR:
    """A bank of :class:`AngleRule` over a repeating period ``t_per`` (seconds)."""

    rules: tuple[AngleRule, ...]
    t_per: float

    def active_rule(self, times: np.ndarray) -> np.ndarray:
        """Index of the rule active at each time (the latest to begin; ties to the lower index)."""
        begins = np.array([r.t_begin for r in self.rules])
        order = np.argsort(begins, kind="stable")
        phase = np.mod(np.asarray(times, float), self.t_per)
        return order[np.searchsorted(begins[order], phase, side="right") - 1]

    def angle_commands(self, n_steps: int, dt: float, start: np.ndarray) -> np.ndarray:
        """The (n_steps, n_angles) commanded joint angles, starting from ``start``."""
        active = self.active_rule(np.arange(n_steps) * dt)
        targets = np.array([r.angles for r in self.rules])
        taus = np.array([r.tau for r in self.rules])
        return first_order_lag(active, targets, taus, start, dt)


class TimeBSRGenome(Genome):
    """Vector layout: rule 0 ``[angles..., tau]``, rules 1.. ``[t_begin, angles..., tau]``.

    ``t_begin`` maps [-1, 1] onto [0, t_per]; each angle onto its joint's limits; tau is
    log-scaled onto ``tau_range`` (uniform in the vector = log-uniform in tau).
    """

    def __init__(self, n_rules: int, angle_limits: np.ndarray, t_per: float,
                 tau_range: tuple[float, float] = (0.02, 1.0)) -> None:
        if n_rules < 1 or t_per <= 0 or not 0 < tau_range[0] < tau_range[1]:
            raise ValueError(f"TimeBSRGenome needs n_rules >= 1, t_per > 0, 0 < tau_min < tau_max; "
                             f"got {n_rules}, {t_per}, {tau_range}")
        self.limits = np.asarray(angle_limits, float)
        self.t_per = float(t_per)
        self.log_tau = (math.log(tau_range[0]), math.log(tau_range[1]))  # math: as on every CPU
        n_angles = len(self.limits)
        kinds, rule_of = [], []
        for rule in range(n_rules):
            entries = ([] if rule == 0 else [ParamKind.TIME]) + [ParamKind.ANGLE] * n_angles + [ParamKind.TIME_CONSTANT]
            kinds += [k.value for k in entries]
            rule_of += [rule] * len(entries)
        self.kinds, self.rule_of = np.array(kinds), np.array(rule_of)

    def holding(self, angles: np.ndarray | None = None, tau: float = 0.1) -> np.ndarray:
        """The vector of a controller whose rules all hold ``angles`` (default: the rest pose, 0)."""
        angles = np.zeros(len(self.limits)) if angles is None else np.asarray(angles, float)
        begins = np.arange(self.n_rules) * self.t_per / self.n_rules
        return self.encode(TimeBSR(tuple(AngleRule(float(b), tuple(angles), tau) for b in begins), self.t_per))

    def decode(self, vector: np.ndarray) -> TimeBSR:
        vector = np.asarray(vector, float)
        rules = []
        for rule in range(self.n_rules):
            block = vector[self.rule_slice(rule)]
            t_begin = 0.0 if rule == 0 else float(from_unit(block[0], 0.0, self.t_per))
            angles = from_unit(block[-1 - len(self.limits):-1], self.limits[:, 0], self.limits[:, 1])
            tau = math.exp(float(from_unit(block[-1], *self.log_tau)))
            rules.append(AngleRule(t_begin, tuple(map(float, angles)), tau))
        return TimeBSR(tuple(rules), self.t_per)

    def encode(self, controller: TimeBSR) -> np.ndarray:
        if len(controller.rules) != self.n_rules:
            raise ValueError(f"expected {self.n_rules} rules, got {len(controller.rules)}")
        parts = []
        for rule, r in enumerate(controller.rules):
            if len(r.angles) != len(self.limits):
                raise ValueError(f"rule {rule}: expected {len(self.limits)} angles, got {len(r.angles)}")
            if rule > 0:
                parts.append([to_unit(r.t_begin, 0.0, self.t_per)])
            parts.append(to_unit(np.array(r.angles), self.limits[:, 0], self.limits[:, 1]))
            parts.append([to_unit(math.log(r.tau), *self.log_tau)])
        return np.concatenate([np.atleast_1d(np.asarray(x, float)) for x in parts])


class SymmetricTimeBSRGenome(TimeBSRGenome):
    """A time-based controller whose second half-period mirrors its first, left for right.

    The vector holds ``n_rules`` rules over the first half of the period (the layout of
    :class:`TimeBSRGenome` on ``t_per / 2``); each is played again half a period later with its
    targets mirrored (``mirror = (index, sign)``: ``mirrored = sign * angles[index]``, from
    :meth:`ArticulatedSpec.mirror_angles`), so a step of one leg is followed by the same step of the
    other. Half the parameters of a controller of ``2 n_rules`` rules (Rex: 43 against 87),
    the symmetry the paper's future work proposes to exploit.
    """

    def __init__(self, n_rules: int, angle_limits: np.ndarray, t_per: float, mirror: tuple[np.ndarray, np.ndarray],
                 tau_range: tuple[float, float] = (0.02, 1.0)) -> None:
        super().__init__(n_rules, angle_limits, t_per / 2, tau_range)
        self.full_period = float(t_per)
        self.mirror_index, self.mirror_sign = (np.asarray(m) for m in mirror)

    def decode(self, vector: np.ndarray) -> TimeBSR:
        half = super().decode(vector)
        mirrored = tuple(AngleRule(r.t_begin + half.t_per, tuple(map(float, self.mirror_sign * np.array(r.angles)[self.mirror_index])),
                                   r.tau) for r in half.rules)
        return TimeBSR(half.rules + mirrored, self.full_period)

    def encode(self, controller: TimeBSR) -> np.ndarray:
        """The vector of a symmetric controller (its first half; the second must be its mirror)."""
        if len(controller.rules) != 2 * self.n_rules:
            raise ValueError(f"expected {2 * self.n_rules} rules (a half and its mirror), got {len(controller.rules)}")
        first = controller.rules[: self.n_rules]
        return super().encode(TimeBSR(first, self.t_per))
