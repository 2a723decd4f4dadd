"""Tasks of the articulated figures: bound, walk, turn (paper §2.1-2.2).

All read an :class:`ArticulatedTrajectory` of one segment of motion. Directions are relative to
where the figure faced when the segment began (its root's heading), so a task started after a
prelude (walk, then turn, then walk again) scores the new segment on its own terms. A fall (the
root tilting past 60 degrees or sinking below its fall height) ends the simulation early and is
penalized by ``fall_penalty``.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from bsr_gym.sim.rods import ArticulatedTrajectory
from bsr_gym.tasks.base import Task
from bsr_gym.tasks.footfalls import alternating_forward_steps, footfalls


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
    ahead = np.array([np.cos(yaw[0]), np.sin(yaw[0])])
    travel = trajectory.com[-1, :2] - trajectory.com[0, :2]
    up_z = matrices[:, 2, 2]
    return {
        "forward": float(travel @ ahead),
        "sideways": float(abs(travel @ np.array([-ahead[1], ahead[0]]))),
        "turn_deg": float(np.degrees(yaw[-1] - yaw[0])),
        "min_up": float(up_z.min()),
        "fell": float(trajectory.fell),
        "seconds": float(trajectory.times[-1]),
    }


class Locomotion(Task):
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

    def score(self, trajectory: ArticulatedTrajectory) -> tuple[float, dict[str, float]]:
        t = motion_terms(trajectory)
        gained = 0.0 if self.forfeit_on_fall and t["fell"] else t["forward"]
        fitness = (gained - self.side_weight * t["sideways"]
                   - self.turn_weight * abs(np.radians(t["turn_deg"])) - self.fall_penalty * t["fell"])
        if self.alive_bonus:
            fitness += self.alive_bonus * t["seconds"]
        if self.needs_feet:
            t["forward_steps"] = float(forward_steps(trajectory))
            fitness += self.step_bonus * t["forward_steps"]
        return float(fitness), t


def forward_steps(trajectory: ArticulatedTrajectory) -> int:
    """Longest run of alternating forward footfalls in a trajectory that tracked the feet."""
    feet = trajectory.feet
    yaw = headings(trajectory.root_orientation[:1])[0]
    events = footfalls(feet[:, :, 2], feet, trajectory.times)
    return alternating_forward_steps(events, feet[0], np.array([np.cos(yaw), np.sin(yaw)]))


class Turn(Task):
    """fitness = 1 - |net turn - 90 deg| / 90 deg - fall_penalty x fell.

    1 for a turn of exactly 90 degrees to the left (counter-clockwise seen from above), 0 for no
    turn or a turn of 180; turning the wrong way scores below zero.
    """

    name = "turn"
    terms = MOTION_TERMS
    diverged_fitness = -10.0

    def __init__(self, target_deg: float = 90.0, fall_penalty: float = 1.0) -> None:
        self.target, self.fall_penalty = target_deg, fall_penalty

    def score(self, trajectory: ArticulatedTrajectory) -> tuple[float, dict[str, float]]:
        t = motion_terms(trajectory)
        fitness = 1.0 - abs(t["turn_deg"] - self.target) / abs(self.target) - self.fall_penalty * t["fell"]
        return float(fitness), t
