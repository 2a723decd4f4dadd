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

from bsr_gym.sim.articulated import ArticulatedTrajectory
from bsr_gym.tasks.base import Task


def headings(orientations: np.ndarray) -> np.ndarray:
    """Unwrapped yaw (rad) of the root's forward (x) axis at each sample."""
    forward = Rotation.from_quat(orientations).as_matrix()[:, :, 0]
    return np.unwrap(np.arctan2(forward[:, 1], forward[:, 0]))


def motion_terms(trajectory: ArticulatedTrajectory) -> dict[str, float]:
    """Forward and sideways travel of the centre of mass, net turn and uprightness."""
    yaw = headings(trajectory.root_orientation)
    ahead = np.array([np.cos(yaw[0]), np.sin(yaw[0])])
    travel = trajectory.com[-1, :2] - trajectory.com[0, :2]
    up_z = Rotation.from_quat(trajectory.root_orientation).as_matrix()[:, 2, 2]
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
    + alive_bonus x seconds simulated.

    Distances in metres, of the centre of mass, along and across the heading at the start. The
    alive bonus (per second before a fall ends the motion, as Gymnasium's Humanoid pays per step)
    is for the unstable biped: without it, lunging forward and falling beats every first step.
    """

    def __init__(self, name: str, side_weight: float = 0.0, turn_weight: float = 0.0, fall_penalty: float = 1.0,
                 alive_bonus: float = 0.0) -> None:
        self.name, self.side_weight, self.turn_weight, self.fall_penalty = name, side_weight, turn_weight, fall_penalty
        self.alive_bonus = alive_bonus
        self.diverged_fitness = -10.0

    def score(self, trajectory: ArticulatedTrajectory) -> tuple[float, dict[str, float]]:
        t = motion_terms(trajectory)
        fitness = (t["forward"] - self.side_weight * t["sideways"]
                   - self.turn_weight * abs(np.radians(t["turn_deg"])) - self.fall_penalty * t["fell"])
        if self.alive_bonus:
            fitness += self.alive_bonus * t["seconds"]
        return float(fitness), t


class Turn(Task):
    """fitness = 1 - |net turn - 90 deg| / 90 deg - fall_penalty x fell.

    1 for a turn of exactly 90 degrees to the left (counter-clockwise seen from above), 0 for no
    turn or a turn of 180; turning the wrong way scores below zero.
    """

    name = "turn"
    diverged_fitness = -10.0

    def __init__(self, target_deg: float = 90.0, fall_penalty: float = 1.0) -> None:
        self.target, self.fall_penalty = target_deg, fall_penalty

    def score(self, trajectory: ArticulatedTrajectory) -> tuple[float, dict[str, float]]:
        t = motion_terms(trajectory)
        fitness = 1.0 - abs(t["turn_deg"] - self.target) / abs(self.target) - self.fall_penalty * t["fell"]
        return float(fitness), t


TASKS = {
    "bound": lambda: Locomotion("bound", fall_penalty=0.0),
    "walk": lambda: Locomotion("walk", side_weight=0.5, fall_penalty=1.0),
    "turn": lambda: Turn(),
    "biped_walk": lambda: Locomotion("biped_walk", turn_weight=0.5, fall_penalty=1.0, alive_bonus=0.5),
}
