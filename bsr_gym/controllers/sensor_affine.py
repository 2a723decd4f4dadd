"""Sensor BSR with affine responses: a rule answers its stimulus with a posture that moves with the senses.

Each rule keeps the paper's stimulus (a hyperrectangle of normalized senses, §2.2), its
arbitration (the most specific stimulus holding the sense point wins) and its default (no
stimulus holds it: the last targets stay). Its response becomes the rule's target posture plus a
linear function of where the sense point lies in the box:

    target = angles + gains @ (s - centre),   centre = (low + high) / 2

so a rule is a local linear feedback law around the posture it holds at the box's centre. With all
gains zero it is the paper's constant rule, and the motion is the sensor BSR controller's, bit for
bit (tested). A target is kept within the joint's angle limits (or within the rule's own angle,
where that lies outside them), as the paper's targets are.

Layout per rule: ``[a_1..a_S, b_1..b_S, angle_1..angle_J, gain_11..gain_JS]`` (gains row by row,
one row per joint); a gain entry in [-1, 1] maps onto [-``GAIN_SCALE``, ``GAIN_SCALE``] rad per
normalized sense unit, so the vector's 0 is a zero gain. Bob with 10 rules: 10 x (2 x 34 + 20 +
20 x 34) = 7,680 parameters.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bsr_gym.controllers.genome import ParamKind, from_unit, to_unit
from bsr_gym.controllers.sensor_bsr import SensorBSR, SensorBSRGenome, SensorPolicy, SensorRule

GAIN_SCALE = 0.2  # rad of target per normalized sense unit, at a gain entry of +-1


@dataclass(frozen=True)
class SensorAffineRule(SensorRule):
    """A sensor rule whose response moves with the senses: ``gains`` (joints x senses, rad per
    normalized sense unit) about the box's centre."""

    gains: tuple[tuple[float, ...], ...] = ()


@dataclass(frozen=True)
class SensorAffineBSR(SensorBSR):
    """A bank of :class:`SensorAffineRule`, with the joints' angle limits its targets keep to."""

    limits: tuple[tuple[float, float], ...] = ()

    def policy(self, senses, start_command: np.ndarray, dt: float, record: bool = False) -> SensorAffinePolicy:
        return SensorAffinePolicy(self, senses, start_command, dt, record)


class SensorAffinePolicy(SensorPolicy):
    """:class:`SensorPolicy` with each chosen rule's targets moved by its gains."""

    def __init__(self, controller: SensorAffineBSR, senses, start_command: np.ndarray, dt: float, record: bool) -> None:
        super().__init__(controller, senses, start_command, dt, record)
        self.gains = np.array([r.gains for r in controller.rules], float)  # (rules, joints, senses)
        self.centre = (self.low + self.high) / 2
        limits = np.asarray(controller.limits, float)
        # a target keeps to the joint's limits, widened to the rule's own angle (which a zero gain then leaves as it is)
        self.floor = np.minimum(limits[:, 0], self.targets)
        self.ceiling = np.maximum(limits[:, 1], self.targets)

    def respond(self, rule: int, s: np.ndarray) -> np.ndarray:
        """The rule's posture moved by its gains about its box's centre (``s`` is inside the box: finite)."""
        target = self.targets[rule] + self.gains[rule] @ (s - self.centre[rule])
        return np.minimum(np.maximum(target, self.floor[rule]), self.ceiling[rule])


class SensorAffineGenome(SensorBSRGenome):
    """The sensor genome with a gain matrix after each rule's angles (see the module docstring)."""

    def __init__(self, n_rules: int, n_senses: int, angle_limits: np.ndarray) -> None:
        super().__init__(n_rules, n_senses, angle_limits)
        joints = len(self.limits)
        per_rule = ([ParamKind.STIMULUS.value] * (2 * n_senses) + [ParamKind.ANGLE.value] * joints
                    + [ParamKind.GAIN.value] * (joints * n_senses))
        self.kinds = np.array(per_rule * n_rules)
        self.rule_of = np.repeat(np.arange(n_rules), len(per_rule))

    def _split(self, vector: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        table = np.asarray(vector, float).reshape(self.n_rules, -1)
        constant = 2 * self.n_senses + len(self.limits)
        return table[:, :constant], table[:, constant:].reshape(self.n_rules, len(self.limits), self.n_senses)

    def decode(self, vector: np.ndarray) -> SensorAffineBSR:
        constant, gains = self._split(vector)
        paper = super().decode_table(constant)
        gains = from_unit(gains, -GAIN_SCALE, GAIN_SCALE)
        rules = tuple(SensorAffineRule(r.low, r.high, r.angles, tuple(tuple(map(float, row)) for row in g))
                      for r, g in zip(paper.rules, gains))
        return SensorAffineBSR(rules, tuple((float(lo), float(hi)) for lo, hi in self.limits))

    def encode(self, controller: SensorAffineBSR) -> np.ndarray:
        constant = super().encode(controller).reshape(self.n_rules, -1)
        shape = (len(self.limits), self.n_senses)
        if any(np.shape(r.gains) != shape for r in controller.rules):
            raise ValueError(f"a rule needs a gain matrix of {shape[0]} joints x {shape[1]} senses")
        gains = np.array([to_unit(np.array(r.gains, float), -GAIN_SCALE, GAIN_SCALE) for r in controller.rules])
        return np.concatenate([constant, gains.reshape(self.n_rules, -1)], axis=1).ravel()

    def response_slices(self, rule: int) -> tuple[slice, ...]:
        """The rule's angles and its gains."""
        angles, = super().response_slices(rule)
        return angles, slice(angles.stop, self.rule_slice(rule).stop)

    def new_response(self, x: np.ndarray, rule: int, rng: np.random.Generator) -> None:
        """A random posture, as the paper's new rule has, and zero gains: it starts as the paper's rule."""
        super().new_response(x, rule, rng)
        x[self.response_slices(rule)[1]] = 0.0

    def from_paper(self, vector: np.ndarray) -> np.ndarray:
        """The vector of the affine controller that is the sensor BSR controller ``vector`` (zero gains)."""
        table = np.asarray(vector, float).reshape(self.n_rules, -1)
        return np.concatenate([table, np.zeros((self.n_rules, len(self.limits) * self.n_senses))], axis=1).ravel()
