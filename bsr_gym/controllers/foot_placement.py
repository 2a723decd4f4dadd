"""A foot-placement walker for bipeds: state feedback in the manner of SIMBICON, 12 gains.

Not a BSR controller: the reference against which Bob's sensor BSR controllers are read
(docs/results.md). Where a sensor BSR rule reads the filtered, normalized senses and holds a
posture, this walker reads the figure's raw state (the root's position, orientation and velocity,
the soles' positions) and keeps two things of its own, a stance leg and the time since the feet
last traded. It decides at the sensor controller's rate (48 Hz) and its targets are followed with
the sensor controller's 50 ms lag, so what separates the two is the feedback law, not the timing.

Every decision:

- the stance leg trades when the swing foot lands after half a swing (``swing_time``), or when the
  swing has lasted 1.5 of them;
- the swing hip aims the leg at ``theta0 + cd d + cv v`` (fore-aft) and ``psi0 + cd_side d +
  cv_side v`` (sideways), ``d`` the root's offset from the stance foot and ``v`` its velocity, both
  in the heading's frame;
- the swing knee folds (``swing_knee``) in the first half of the swing, and the stance knee is
  nearly straight;
- the stance hip turns the pelvis back toward upright: pitch toward ``lean`` (gain ``k_pitch``,
  rate damping ``kd_pitch``) and roll toward 0 (``k_roll``). Every other joint holds its rest angle.

Gains map from the vector's [-1, 1] linearly onto ``RANGES`` (:class:`FootPlacementGenome`).
The figure needs the joints ``{left,right}_thigh.theta``, ``..._thigh.psi`` and ``..._shin.theta``
and two feet, the left shin's and the right shin's, in that order (Bob's).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from bsr_gym.controllers.genome import Genome, ParamKind, from_unit, to_unit
from bsr_gym.controllers.sensor_bsr import COMMAND_TAU, steps_per_control

# gain -> (low, high): what the vector's -1 and +1 decode to
RANGES = {"theta0": (-0.5, 0.5), "cd": (-1.5, 1.5), "cv": (-1.5, 1.5), "psi0": (-0.3, 0.3),
          "cd_side": (-1.5, 1.5), "cv_side": (-1.5, 1.5), "swing_knee": (0.0, 1.5), "swing_time": (0.15, 0.8),
          "k_pitch": (-3.0, 3.0), "k_roll": (-3.0, 3.0), "lean": (-0.5, 0.5), "kd_pitch": (-0.5, 0.5)}
GAINS = tuple(RANGES)
THETA_RANGE, PSI_RANGE = (-1.0, 0.6), (-0.3, 0.3)  # rad: where the hips' targets are kept (Bob's hips)
STRAIGHT_KNEE = 0.05  # rad: the stance knee's, and the swing knee's after mid-swing
SIDES = ("left", "right")
NEEDED_JOINTS = tuple(f"{side}_{joint}" for side in SIDES for joint in ("thigh.theta", "thigh.psi", "shin.theta"))


@dataclass(frozen=True)
class FootPlacement:
    """The walker's gains (:data:`GAINS`, radians, seconds and their ratios)."""

    gains: dict

    def policy(self, angle_names, start_command: np.ndarray, dt: float) -> FootPlacementPolicy:
        """A fresh walker for one motion (it keeps a stance leg and a clock)."""
        return FootPlacementPolicy(self, angle_names, start_command, dt)


class FootPlacementPolicy:
    """One motion's walker: ``policy(i, q, body)`` gives the commanded angles of physics step ``i``
    from the joint angles ``q``, reading ``body``'s root state and soles (any engine's body)."""

    def __init__(self, controller: FootPlacement, angle_names, start_command: np.ndarray, dt: float) -> None:
        self.g = {name: float(value) for name, value in controller.gains.items()}
        self.g["swing_time"] = float(np.clip(self.g["swing_time"], *RANGES["swing_time"]))
        self.index = {name: k for k, name in enumerate(angle_names)}
        self.every, self.rate = steps_per_control(dt), 1.0 / dt
        self.alpha = 1.0 - np.exp(-dt / COMMAND_TAU)  # the sensor controller's first-order command lag
        self.command = np.array(start_command, float)
        self.stance, self.since, self.target = 1, 0, np.zeros(len(angle_names))

    def __call__(self, i: int, q: np.ndarray, body) -> np.ndarray:
        if i % self.every == 0:
            self.target = self.decide(i, q, body)
        self.command += (self.target - self.command) * self.alpha
        return self.command

    def decide(self, i: int, q: np.ndarray, body) -> np.ndarray:
        """The joint targets from now to the next decision."""
        g, k = self.g, self.index
        state = body.get_state(self.command)
        yaw, pitch, roll = Rotation.from_quat(state.base_orientation).as_euler("ZYX")
        heading = np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])
        feet = body.foot_positions()
        swing = 1 - self.stance
        # the offset from the foot that stood until now (on the step the feet trade, the one that lifts)
        d = heading @ (np.array(state.base_position[:2]) - feet[self.stance, :2])
        v = heading @ np.array(state.base_linear[:2])
        phase = (i - self.since) / self.rate / g["swing_time"]
        if (phase > 0.5 and feet[swing, 2] < 0.01) or phase > 1.5:  # landed, or too long in the air
            self.stance, self.since, phase, swing = swing, i, 0.0, self.stance
        sw, st = SIDES[swing], SIDES[self.stance]
        side = 1.0 if sw == "left" else -1.0
        t = np.zeros_like(self.target)
        t[k[f"{sw}_thigh.theta"]] = np.clip(-(g["theta0"] + g["cd"] * d[0] + g["cv"] * v[0]), *THETA_RANGE)
        t[k[f"{sw}_thigh.psi"]] = np.clip(side * g["psi0"] + g["cd_side"] * d[1] + g["cv_side"] * v[1], *PSI_RANGE)
        t[k[f"{sw}_shin.theta"]] = g["swing_knee"] if phase < 0.5 else STRAIGHT_KNEE
        t[k[f"{st}_shin.theta"]] = STRAIGHT_KNEE
        t[k[f"{st}_thigh.theta"]] = np.clip(q[k[f"{st}_thigh.theta"]] + g["k_pitch"] * (pitch - g["lean"])
                                            + g["kd_pitch"] * state.base_angular[1], *THETA_RANGE)
        t[k[f"{st}_thigh.psi"]] = np.clip(q[k[f"{st}_thigh.psi"]] + g["k_roll"] * roll, *PSI_RANGE)
        return t


class FootPlacementGenome(Genome):
    """Vector layout: the 12 gains of :data:`GAINS`, each mapped linearly onto its :data:`RANGES`.
    One rule (a walker has no rules); its entries are gains."""

    def __init__(self) -> None:
        self.kinds = np.array([ParamKind.GAIN.value] * len(GAINS))
        self.rule_of = np.zeros(len(GAINS), int)
        self.low, self.high = (np.array([RANGES[name][end] for name in GAINS]) for end in (0, 1))

    def decode(self, vector: np.ndarray) -> FootPlacement:
        gains = from_unit(np.asarray(vector, float), self.low, self.high)
        return FootPlacement({name: float(value) for name, value in zip(GAINS, gains)})

    def encode(self, controller: FootPlacement) -> np.ndarray:
        return to_unit(np.array([controller.gains[name] for name in GAINS], float), self.low, self.high)


def check_biped(spec) -> None:
    """Raise a ValueError naming what ``spec`` lacks for the foot-placement walker."""
    missing = [name for name in NEEDED_JOINTS if name not in spec.angle_names]
    feet = [spec.contact_points[k][0] for k in spec.foot_indices] if hasattr(spec, "contact_points") else []
    if missing or feet != [f"{side}_shin" for side in SIDES]:
        raise ValueError(f"controller='foot-placement' walks a biped with the joints {', '.join(NEEDED_JOINTS)} and two "
                         f"feet, the left and right shins' (as Bob); {spec.name} "
                         + (f"has no {', '.join(missing)}" if missing else f"has the feet {feet or 'of a robot'}"))
