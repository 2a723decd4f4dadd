"""BSR controller with physical sensors (paper §2.2).

Each rule's stimulus is a hyperrectangle in the space of normalized senses
(:mod:`bsr_gym.sim.senses`): a low and a high bound per sense, in [-1, 1]. Its response is a
target angle for every joint. At every control period the filtered senses are read and:

- **arbitration**: when several stimuli contain the sense point, the most specific one (the
  smallest hyperrectangle, by the sum of the logarithms of its widths) wins; ties go to the lower
  rule index;
- **default**: when no stimulus contains it, the last targets are kept (at the start: the angles
  the figure was commanded to hold, i.e. the rest pose or where a prelude left it).

The commanded angles follow the chosen targets with a fixed first-order lag ``COMMAND_TAU``,
as joints would not jump, and the joints' PD controllers track them.

The controller runs at ``CONTROL_RATE`` (48 Hz, every 5th physics step at 240 Hz): senses are
read, filtered and arbitrated at that rate, while the lag and the PD torques run every step.
Senses filtered to a 3 Hz cutoff lose nothing at 48 Hz, and reading them every step made an
evaluation 1.7-1.9x slower than the time-based controller's (benchmarks/bench_sensor.py).

Parameters: rules x (2 x senses + angles); with 10 rules Bob has 10 x (2 x 34 + 20) = 880 and
Rex 10 x (2 x 54 + 20) = 1280, the paper's counts.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bsr_gym.compiled import njit
from bsr_gym.controllers.genome import Genome, ParamKind, from_unit, to_unit

COMMAND_TAU = 0.05  # s
CONTROL_RATE = 48.0  # Hz
MIN_WIDTH = 1e-6  # widths below this count as this, so volumes stay finite
_RECORD_EVERY = 2  # control periods between recorded sense points


@njit(cache=True)
def _arbitrate(low: np.ndarray, high: np.ndarray, log_volume: np.ndarray, s: np.ndarray) -> int:
    """The most specific rule whose stimulus holds ``s`` (the lowest index on a tie), or -1.
    One compiled pass: numpy's version was a fifth of a sensor motion's time outside the engine."""
    chosen, smallest = -1, np.inf
    for rule in range(low.shape[0]):
        if log_volume[rule] >= smallest:
            continue
        inside = True
        for k in range(s.shape[0]):
            if not (low[rule, k] <= s[k] <= high[rule, k]):  # a NaN sense is inside no stimulus
                inside = False
                break
        if inside:
            chosen, smallest = rule, log_volume[rule]
    return chosen


def steps_per_control(dt: float) -> int:
    """Physics steps of ``dt`` seconds per control period at ``CONTROL_RATE``."""
    return max(1, round(1.0 / (CONTROL_RATE * dt)))


@dataclass(frozen=True)
class SensorRule:
    """A stimulus (``low``/``high`` per normalized sense) and its response (joint targets, rad)."""

    low: tuple[float, ...]
    high: tuple[float, ...]
    angles: tuple[float, ...]


@dataclass(frozen=True)
class SensorBSR:
    """A bank of :class:`SensorRule`."""

    rules: tuple[SensorRule, ...]

    def policy(self, senses, start_command: np.ndarray, dt: float, record: bool = False) -> "SensorPolicy":
        return SensorPolicy(self, senses, start_command, dt, record)


class SensorPolicy:
    """The closed loop of one motion: senses in at the control rate, commanded angles out every step."""

    def __init__(self, controller: SensorBSR, senses, start_command: np.ndarray, dt: float, record: bool) -> None:
        rules = controller.rules
        self.low = np.array([r.low for r in rules])
        self.high = np.array([r.high for r in rules])
        self.targets = np.array([r.angles for r in rules])
        widths = np.maximum(self.high - self.low, MIN_WIDTH)  # math.log: as on every CPU
        self.log_volume = np.array([[math.log(w) for w in rule] for rule in widths]).sum(axis=1)
        self.senses = senses
        senses.reset()
        self.command = np.array(start_command, float)
        self.target = self.command.copy()
        self.alpha = 1.0 - math.exp(-dt / COMMAND_TAU)
        self.fired = np.zeros(len(rules), bool)  # which rules were ever chosen
        self.every = steps_per_control(dt)
        senses.set_period(self.every * dt)
        self.record_every = self.every * _RECORD_EVERY if record else 0
        self.recorded: list[np.ndarray] = []

    def choose(self, s: np.ndarray) -> int:
        """The rule arbitration picks for sense point ``s``, or -1 when no stimulus contains it."""
        return _arbitrate(self.low, self.high, self.log_volume, s)

    def respond(self, rule: int, s: np.ndarray) -> np.ndarray:
        """The targets of the chosen ``rule`` at sense point ``s``: the paper's rule holds its posture."""
        return self.targets[rule]

    def __call__(self, i: int, angles) -> np.ndarray:
        """The commanded angles of physics step ``i``; ``angles()`` reads the joints (at the control rate)."""
        if i % self.every == 0:
            s = self.senses.read(angles())
            if self.record_every and i % self.record_every == 0:
                self.recorded.append(s)
            rule = self.choose(s)
            if rule >= 0:
                self.target = self.respond(rule, s)
                self.fired[rule] = True
        self.command += (self.target - self.command) * self.alpha
        return self.command


class SensorBSRGenome(Genome):
    """Vector layout per rule: ``[a_1..a_S, b_1..b_S, angle_1..angle_J]``.

    A sense's bounds are ``min(a, b)`` and ``max(a, b)`` (normalized sense units, as the vector),
    so every vector is a valid controller; angles map onto their joint limits.
    """

    def __init__(self, n_rules: int, n_senses: int, angle_limits: np.ndarray) -> None:
        if n_rules < 1 or n_senses < 1:
            raise ValueError(f"SensorBSRGenome needs n_rules >= 1 and n_senses >= 1, got {n_rules}, {n_senses}")
        self.n_senses, self.limits = int(n_senses), np.asarray(angle_limits, float)
        per_rule = [ParamKind.STIMULUS.value] * (2 * n_senses) + [ParamKind.ANGLE.value] * len(self.limits)
        self.kinds = np.array(per_rule * n_rules)
        self.rule_of = np.repeat(np.arange(n_rules), len(per_rule))

    def decode(self, vector: np.ndarray) -> SensorBSR:
        return self.decode_table(np.asarray(vector, float).reshape(self.n_rules, -1))

    def decode_table(self, table: np.ndarray) -> SensorBSR:
        """The controller of a (rules, 2S + J) table of the vector's entries."""
        a, b = table[:, : self.n_senses], table[:, self.n_senses : 2 * self.n_senses]
        angles = from_unit(table[:, 2 * self.n_senses :], self.limits[:, 0], self.limits[:, 1])
        low, high = np.minimum(a, b), np.maximum(a, b)
        return SensorBSR(tuple(SensorRule(tuple(map(float, lo)), tuple(map(float, hi)), tuple(map(float, an)))
                               for lo, hi, an in zip(low, high, angles)))

    def encode(self, controller: SensorBSR) -> np.ndarray:
        if len(controller.rules) != self.n_rules:
            raise ValueError(f"expected {self.n_rules} rules, got {len(controller.rules)}")
        rows = []
        for r in controller.rules:
            if len(r.low) != self.n_senses or len(r.high) != self.n_senses or len(r.angles) != len(self.limits):
                raise ValueError(f"a rule needs {self.n_senses} low and high bounds and {len(self.limits)} angles")
            rows.append(np.concatenate([r.low, r.high, to_unit(np.array(r.angles), self.limits[:, 0], self.limits[:, 1])]))
        return np.concatenate(rows)

    def stimulus_slices(self, rule: int) -> tuple[slice, slice]:
        """The vector slices of one rule's two bound vectors."""
        start = self.rule_slice(rule).start
        return slice(start, start + self.n_senses), slice(start + self.n_senses, start + 2 * self.n_senses)

    def response_slices(self, rule: int) -> tuple[slice, ...]:
        """The vector slices of one rule's response: its angles."""
        start = self.stimulus_slices(rule)[1].stop
        return (slice(start, start + len(self.limits)),)

    def new_response(self, x: np.ndarray, rule: int, rng: np.random.Generator) -> None:
        """A new rule's response, in place: a uniformly random posture (the relevance heuristic's)."""
        angles = self.response_slices(rule)[0]
        x[angles] = rng.uniform(-1.0, 1.0, angles.stop - angles.start)
