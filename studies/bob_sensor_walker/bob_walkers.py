"""Bob's feedback walkers, as ``policy(i, q, body)`` of :meth:`ArticulatedEnv.play_policy`.

The policies that studies/bob_sensor_walker/bob_feedback_walker.py searches and studies/bob_sensor_walker/bob_imitation.py copies:

- :class:`FootPlacement`: the state walker (raw state, a phase clock of its own; gains ``GAINS``);
- :class:`SenseWalker`: a foot-placement law over only the senses a sensor BSR controller reads
  (gains ``SENSE_GAINS``);
- :class:`NeuralSenseWalker`, :class:`LinearSenseWalker`: the MLP and linear policies of
  ``BSR/BobBipedPolicy-v0`` over those senses.

The last three share :class:`LaggedSenseReader`: the filtered, normalized senses every 48 Hz and
the sensor controller's 50 ms command lag after the targets (``lag=False``, ``filtered=False``:
the controls without them).
"""
from __future__ import annotations

from abc import ABC, abstractmethod

import bsr_gym  # noqa: F401  (first: it imports PyBullet without its banner)
import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from bsr_gym.controllers.genome import from_unit, to_unit
from bsr_gym.controllers.sensor_bsr import COMMAND_TAU, steps_per_control
from bsr_gym.envs.policy_search import POLICIES, PolicyGenome, act
from bsr_gym.sim.senses import PybulletSenses

GAINS = ("theta0", "cd", "cv", "psi0", "cd_side", "cv_side", "swing_knee", "swing_time", "k_pitch", "k_roll",
         "lean", "kd_pitch")
START = (0.2, 0.5, 0.2, 0.05, 0.5, 0.2, 0.6, 0.35, 0.5, 0.5, 0.0, 0.05)
EVERY = 5  # physics steps between decisions: 48 Hz, the sensor controller's rate


def lag_alpha(lag: bool | float, dt: float = 1 / 240) -> float:
    """The per-step weight of a first-order command lag: ``True`` is the sensor BSR's
    (COMMAND_TAU, 50 ms), a number its time constant in seconds (a curriculum's smaller lags),
    ``False`` or 0 none (1.0: the command is the target)."""
    tau = COMMAND_TAU if lag is True else float(lag)
    return 1.0 - np.exp(-dt / tau) if tau > 0 else 1.0


class FootPlacement:
    """The walker's policy for one motion (``policy(i, q, body)`` of ``play_policy``)."""

    def __init__(self, gains, character, lag: bool | float = False) -> None:
        angle_names = character.angle_names
        self.g = dict(zip(GAINS, gains))
        # with ``lag`` its targets are followed with the sensor BSR's first-order lag (COMMAND_TAU),
        # as a sensor controller imitating it would follow them
        self.alpha = lag_alpha(lag)
        self.command = None
        self.g["swing_time"] = float(np.clip(self.g["swing_time"], 0.15, 0.8))
        self.index = {name: k for k, name in enumerate(angle_names)}
        self.stance, self.since, self.target = 1, 0, np.zeros(len(angle_names))

    def __call__(self, i: int, q: np.ndarray, body) -> np.ndarray:
        target = self.decide(i, q, body)
        if self.alpha == 1.0:
            return target
        if self.command is None:
            self.command = np.zeros_like(target)  # Bob's rest pose: every angle 0
        self.command += (target - self.command) * self.alpha
        return self.command

    def decide(self, i: int, q: np.ndarray, body) -> np.ndarray:
        """The joint targets now (every EVERY steps; held in between)."""
        if i % EVERY:
            return self.target
        g, k, c = self.g, self.index, body.world.client
        position, orientation = p.getBasePositionAndOrientation(body.id, physicsClientId=c)
        linear, angular = p.getBaseVelocity(body.id, physicsClientId=c)
        yaw, pitch, roll = Rotation.from_quat(orientation).as_euler("ZYX")
        heading = np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])
        feet = body.foot_positions()
        swing = 1 - self.stance
        # the offset from the foot that stood until now (on the step the feet trade, the one that lifts)
        d = heading @ (np.array(position[:2]) - feet[self.stance, :2])
        v = heading @ np.array(linear[:2])
        phase = (i - self.since) / 240 / g["swing_time"]
        if (phase > 0.5 and feet[swing, 2] < 0.01) or phase > 1.5:  # landed, or too long in the air
            self.stance, self.since, phase, swing = swing, i, 0.0, self.stance
        sw, st = ("left", "right")[swing], ("left", "right")[self.stance]
        side = 1.0 if sw == "left" else -1.0
        t = np.zeros_like(self.target)
        t[k[f"{sw}_thigh.theta"]] = np.clip(-(g["theta0"] + g["cd"] * d[0] + g["cv"] * v[0]), -1.0, 0.6)
        t[k[f"{sw}_thigh.psi"]] = np.clip(side * g["psi0"] + g["cd_side"] * d[1] + g["cv_side"] * v[1], -0.3, 0.3)
        t[k[f"{sw}_shin.theta"]] = g["swing_knee"] if phase < 0.5 else 0.05
        t[k[f"{st}_shin.theta"]] = 0.05
        t[k[f"{st}_thigh.theta"]] = np.clip(q[k[f"{st}_thigh.theta"]] + g["k_pitch"] * (pitch - g["lean"])
                                            + g["kd_pitch"] * angular[1], -1.0, 0.6)
        t[k[f"{st}_thigh.psi"]] = np.clip(q[k[f"{st}_thigh.psi"]] + g["k_roll"] * roll, -0.3, 0.3)
        self.target = t
        return t


SENSE_GAINS = ("theta0", "cd", "cv", "psi0", "cd_side", "cv_side", "swing_knee", "knee_margin", "k_pitch",
               "kd_pitch", "k_roll", "kd_roll", "lean")
SENSE_START = (0.2, 0.5, 0.2, 0.05, 0.5, 0.2, 0.6, 0.1, 0.5, 0.05, 0.5, 0.05, 0.0)
LEG = 0.8  # m, hip to point foot
HIP = 0.1  # m, each hip's offset from the pelvis's middle


class LaggedSenseReader(ABC):
    """What a sensor BSR controller has, for a walker to use (``policy(i, q, body)`` of
    ``play_policy``): the filtered, normalized senses every 48 Hz, and the 50 ms lag after its targets.
    A subclass's :meth:`respond` turns the senses into joint targets."""

    def __init__(self, character, lag: bool | float = True, dt: float = 1 / 240, filtered: bool = True) -> None:
        self.every, self.filtered = steps_per_control(dt), filtered
        self.alpha = lag_alpha(lag, dt)
        self.senses = None
        self.target = np.zeros(len(character.angle_names))  # Bob's rest pose: every angle 0
        self.command = self.target.copy()

    def __call__(self, i: int, q: np.ndarray, body) -> np.ndarray:
        if i % self.every == 0:
            if self.senses is None:
                self.senses = PybulletSenses(body)
                self.senses.set_period(self.every * body.world.config.time_step)
                if not self.filtered:  # a control: the senses as they are now
                    self.senses.keep = 0.0
            self.target = self.respond(self.senses.read(q))
        self.command += (self.target - self.command) * self.alpha
        return self.command

    @abstractmethod
    def respond(self, s: np.ndarray) -> np.ndarray:
        """The joint targets (rad) for the normalized senses ``s``."""


class SenseWalker(LaggedSenseReader):
    """The sense walker: a foot-placement law over the senses (its gains ``SENSE_GAINS``)."""

    def __init__(self, gains, character, lag: bool | float = True, dt: float = 1 / 240, filtered: bool = True) -> None:
        super().__init__(character, lag, dt, filtered)
        self.g = dict(zip(SENSE_GAINS, gains))
        self.index = {name: k for k, name in enumerate(character.angle_names)}

    def respond(self, s: np.ndarray) -> np.ndarray:
        return self.decide(s / self.senses.scale + self.senses.center)

    def decide(self, raw: np.ndarray) -> np.ndarray:
        """The joint targets from the filtered senses (in their units: m/s, rad/s, N, rad)."""
        g, k = self.g, self.index
        vx, vy, wx, wy = raw[1], raw[2], raw[4], raw[5]
        pitch, roll = -np.arcsin(np.clip(raw[7], -1, 1)), np.arcsin(np.clip(raw[8], -1, 1))
        q = raw[14:]
        stance = 0 if raw[10] >= raw[11] else 1
        st, sw = ("left", "right")[stance], ("left", "right")[1 - stance]
        side = 1.0 if sw == "left" else -1.0
        # the centre of mass (about the pelvis) ahead of and beside the stance foot
        d = LEG * np.sin(q[k[f"{st}_thigh.theta"]] + pitch)
        d_side = side * HIP - LEG * np.sin(q[k[f"{st}_thigh.psi"]] + roll)
        t = np.zeros_like(self.target)
        aim = -(g["theta0"] + g["cd"] * d + g["cv"] * vx) - pitch
        t[k[f"{sw}_thigh.theta"]] = np.clip(aim, -1.0, 0.6)
        t[k[f"{sw}_thigh.psi"]] = np.clip(side * g["psi0"] + g["cd_side"] * d_side + g["cv_side"] * vy - roll,
                                          -0.3, 0.3)
        behind = q[k[f"{sw}_thigh.theta"]] - aim
        t[k[f"{sw}_shin.theta"]] = g["swing_knee"] if behind > g["knee_margin"] else 0.05
        t[k[f"{st}_shin.theta"]] = 0.05
        t[k[f"{st}_thigh.theta"]] = np.clip(q[k[f"{st}_thigh.theta"]] + g["k_pitch"] * (pitch - g["lean"])
                                            + g["kd_pitch"] * wy, -1.0, 0.6)
        t[k[f"{st}_thigh.psi"]] = np.clip(q[k[f"{st}_thigh.psi"]] + g["k_roll"] * roll + g["kd_roll"] * wx,
                                          -0.3, 0.3)
        return t


class NeuralSenseWalker(LaggedSenseReader):
    """A neural sense walker: a policy of the policy-search env (``linear`` or ``mlp``, 16 tanh
    units) over the same normalized senses, its joint targets followed with the same 50 ms lag. Its
    weight vector is the one ``BSR/BobBipedPolicy-v0`` takes, so a policy found there (without the
    lag) can seed it."""

    policy = "mlp"

    def __init__(self, weights, character, lag: bool | float = True, dt: float = 1 / 240, filtered: bool = True) -> None:
        super().__init__(character, lag, dt, filtered)
        self.low, self.high = character.angle_limits[:, 0], character.angle_limits[:, 1]
        self.weights, self.layers = np.asarray(weights, float), None
        self.hold = to_unit(self.command, self.low, self.high)

    def respond(self, s: np.ndarray) -> np.ndarray:
        if self.layers is None:
            self.layers = PolicyGenome((len(s), *POLICIES[self.policy], len(self.low))).decode(self.weights)
        return from_unit(act(self.layers, self.hold, np.nan_to_num(s)), self.low, self.high)


class LinearSenseWalker(NeuralSenseWalker):
    """The linear one: ``a = clip(a_hold + W s + b)``, as ARS searches for MuJoCo's walkers."""

    policy = "linear"
