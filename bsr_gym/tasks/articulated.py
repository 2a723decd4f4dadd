"""Tasks of the articulated figures: bound, walk, turn (paper §2.1-2.2).

All read an :class:`ArticulatedTrajectory` of one segment of motion. Directions are relative to
where the figure faced when the segment began (its root's heading), so a task started after a
prelude (walk, then turn, then walk again) scores the new segment on its own terms. A fall (the
root tilting past 60 degrees or sinking below its fall height) ends the simulation early and is
penalized by ``fall_penalty``.
"""
from __future__ import annotations

from abc import abstractmethod

import numpy as np
from scipy.spatial.transform import Rotation

from bsr_gym.sim.rods import ArticulatedTrajectory
from bsr_gym.tasks.base import RunningScore, Task
from bsr_gym.tasks.footfalls import ForwardSteps, Landings, alternating_forward_steps, footfalls


def headings(orientations: np.ndarray) -> np.ndarray:
    """Unwrapped yaw (rad) of the root's forward (x) axis at each sample."""
    return _headings(Rotation.from_quat(orientations).as_matrix())


def _headings(matrices: np.ndarray) -> np.ndarray:
    forward = matrices[:, :, 0]
    return np.unwrap(np.arctan2(forward[:, 1], forward[:, 0]))


MOTION_TERMS = ("forward", "sideways", "turn_deg", "min_up", "fell", "seconds")


def motion_terms(trajectory: ArticulatedTrajectory) -> dict[str, float]:
    """Forward and sideways travel of the centre of mass, net turn and uprightness."""
    matrices = Rotation.from_quat(trajectory.root_orientation).as_matrix()  # once: heading and uprightness
    yaw = _headings(matrices)
    return _terms(trajectory.com[0], trajectory.com[-1], yaw[0], yaw[-1], matrices[:, 2, 2].min(),
                  trajectory.fell, trajectory.times[-1])


def _terms(com_first, com_last, yaw_first, yaw_last, min_up, fell, seconds) -> dict[str, float]:
    ahead = np.array([np.cos(yaw_first), np.sin(yaw_first)])
    travel = com_last[:2] - com_first[:2]
    return {
        "forward": float(travel @ ahead),
        "sideways": float(abs(travel @ np.array([-ahead[1], ahead[0]]))),
        "turn_deg": float(np.degrees(yaw_last - yaw_first)),
        "min_up": float(min_up),
        "fell": float(fell),
        "seconds": float(seconds),
    }


class RunningTerms:
    """:func:`motion_terms` of a motion that grows a sample at a time, each sample read once.

    The same numpy operations on each sample as ``motion_terms`` on all of them (numpy's
    arctan2 gives the same floats on one element as on an array; ``np.unwrap`` is a running
    sum of corrections), so the same floats, not just close ones (tested).
    """

    def __init__(self) -> None:
        self.n = 0  # samples read

    def add(self, seconds: float, com: np.ndarray, orientation) -> None:
        matrix = Rotation.from_quat(np.asarray(orientation, float)).as_matrix()
        yaw = np.arctan2(matrix[1, 0], matrix[0, 0])  # the heading before unwrapping
        up = matrix[2, 2]
        if self.n == 0:
            self.com_first, self.yaw_first, self.correction, self.min_up = com, yaw, None, up
        else:
            # np.unwrap's correction of this step (period 2 pi), added up as its cumsum does
            dd = yaw - self.raw_last
            ddmod = np.mod(dd + np.pi, 2 * np.pi) - np.pi
            if ddmod == -np.pi and dd > 0:
                ddmod = np.float64(np.pi)
            step = ddmod - dd if abs(dd) >= np.pi else 0.0
            self.correction = step if self.correction is None else self.correction + step
            self.min_up = min(self.min_up, up)
        self.raw_last, self.com_last, self.seconds = yaw, com, seconds
        self.n += 1

    def terms(self, fell: bool) -> dict[str, float]:
        yaw_last = self.yaw_first if self.correction is None else self.raw_last + self.correction
        return _terms(self.com_first, self.com_last, self.yaw_first, yaw_last, self.min_up, fell, self.seconds)


class RunningMotionScore(RunningScore):
    """A :class:`MotionTask`'s score of an :class:`ArticulatedMotion` as it grows (its footfalls
    too, for a task that counts them)."""

    def __init__(self, task: "MotionTask") -> None:
        self.task, self.so_far, self.steps = task, RunningTerms(), None

    def score(self, motion) -> tuple[float, dict[str, float]]:
        terms, feet = self.so_far, self.task.needs_feet
        for k in range(terms.n, len(motion.samples)):
            step, com, _, orientation = motion.samples[k]
            terms.add(step * motion.dt, com, orientation)
            if not feet:
                continue
            if k == 0:
                self.landings = Landings(motion.feet[0][:, 2])
                self.steps = ForwardSteps(motion.feet[0], np.array([np.cos(terms.yaw_first), np.sin(terms.yaw_first)]))
            else:
                for event in self.landings.add(step * motion.dt, motion.feet[k][:, 2], motion.feet[k]):
                    self.steps.add(event)
        t = terms.terms(motion.fell)
        if feet:
            t["forward_steps"] = float(self.steps.best)
        return self.task.fitness_of(t)


class MotionTask(Task):
    """A task of an articulated figure whose fitness is a function of :func:`motion_terms` (and,
    for a task that ``needs_feet``, of the longest run of alternating forward footfalls)."""

    def score(self, trajectory: ArticulatedTrajectory) -> tuple[float, dict[str, float]]:
        t = motion_terms(trajectory)
        if self.needs_feet:
            t["forward_steps"] = float(forward_steps(trajectory))
        return self.fitness_of(t)

    def running(self) -> RunningMotionScore:
        return RunningMotionScore(self)

    @abstractmethod
    def fitness_of(self, terms: dict[str, float]) -> tuple[float, dict[str, float]]:
        """(fitness, terms) from the motion's terms."""


class Locomotion(MotionTask):
    """fitness = forward - side_weight x sideways - turn_weight x |net turn (rad)| - fall_penalty x fell
    + alive_bonus x seconds simulated + step_bonus x forward steps (forward counted as 0 after a
    fall with ``forfeit_on_fall``).

    Distances in metres, of the centre of mass, along and across the heading at the start. The
    last three terms are for the unstable biped. The alive bonus is paid per second before a fall
    ends the motion (as Gymnasium's Humanoid pays per step). ``forfeit_on_fall``: a fall also
    forfeits the forward distance, so no lunge or stumbling run outscores staying up. The step
    bonus pays for the longest run of footfalls that alternate feet and each land 5 cm or more
    ahead of that foot's last one (``forward_steps``; feet sampled every 10 physics steps), so that
    walking beats taking two steps and then balancing on them.
    """

    def __init__(self, name: str, side_weight: float = 0.0, turn_weight: float = 0.0, fall_penalty: float = 1.0,
                 alive_bonus: float = 0.0, forfeit_on_fall: bool = False, step_bonus: float = 0.0) -> None:
        self.name, self.side_weight, self.turn_weight, self.fall_penalty = name, side_weight, turn_weight, fall_penalty
        self.alive_bonus, self.forfeit_on_fall, self.step_bonus = alive_bonus, forfeit_on_fall, step_bonus
        self.needs_feet = step_bonus > 0
        self.terms = MOTION_TERMS + (("forward_steps",) if self.needs_feet else ())
        self.diverged_fitness = -10.0

    def fitness_of(self, t: dict[str, float]) -> tuple[float, dict[str, float]]:
        gained = 0.0 if self.forfeit_on_fall and t["fell"] else t["forward"]
        fitness = (gained - self.side_weight * t["sideways"]
                   - self.turn_weight * abs(np.radians(t["turn_deg"])) - self.fall_penalty * t["fell"])
        if self.alive_bonus:
            fitness += self.alive_bonus * t["seconds"]
        if self.needs_feet:
            fitness += self.step_bonus * t["forward_steps"]
        return float(fitness), t


def forward_steps(trajectory: ArticulatedTrajectory) -> int:
    """Longest run of alternating forward footfalls in a trajectory that tracked the feet."""
    feet = trajectory.feet
    yaw = headings(trajectory.root_orientation[:1])[0]
    events = footfalls(feet[:, :, 2], feet, trajectory.times)
    return alternating_forward_steps(events, feet[0], np.array([np.cos(yaw), np.sin(yaw)]))


class Turn(MotionTask):
    """fitness = 1 - |net turn - 90 deg| / 90 deg - fall_penalty x fell.

    1 for a turn of exactly 90 degrees to the left (counter-clockwise seen from above), 0 for no
    turn or a turn of 180; turning the wrong way scores below zero.
    """

    name = "turn"
    terms = MOTION_TERMS
    diverged_fitness = -10.0

    def __init__(self, target_deg: float = 90.0, fall_penalty: float = 1.0) -> None:
        self.target, self.fall_penalty = target_deg, fall_penalty

    def fitness_of(self, t: dict[str, float]) -> tuple[float, dict[str, float]]:
        fitness = 1.0 - abs(t["turn_deg"] - self.target) / abs(self.target) - self.fall_penalty * t["fell"]
        return float(fitness), t
