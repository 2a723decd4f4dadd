"""Mr. Jello's tasks: jump, tumble, shuffle (paper §3, Figures 16–18).

All three read the trajectory of the point masses. The cube's orientation at each step is the
rotation that best maps its rest shape onto the current positions (Kabsch fit), so "rolling over"
and "staying upright" are measured on the whole body, not on one mass.
"""
from __future__ import annotations

import numpy as np

from bsr_gym.sim.mass_spring import MassSpringTrajectory
from bsr_gym.tasks.base import RunningScore, Task


def tilt_angles(rotations: np.ndarray) -> np.ndarray:
    """Angle (rad) between the body's up axis and the world vertical at each step."""
    return np.arccos(np.clip(rotations[:, 2, 2], -1.0, 1.0))


def upright_until(trajectory: MassSpringTrajectory, reference: np.ndarray, max_tilt: float) -> tuple[int, np.ndarray]:
    """The first frame at which the body tilts more than ``max_tilt`` (rad), or the last frame if
    it never does; and the tilt of every frame."""
    tilt = tilt_angles(trajectory.rotations(reference))
    over = np.flatnonzero(tilt > max_tilt)
    return (int(over[0]) if over.size else len(tilt) - 1), tilt


class Jump(Task):
    """Height reached.

    fitness = peak clearance of the lowest mass above the ground (m)
              + 0.1 x peak rise of the centre of mass (m).
    The first term is the jump itself: it is positive only when all eight masses are in the air.
    The small second term rewards straining upward before he leaves the ground, so searches get
    a slope instead of a plateau of zeros.
    """

    name = "jump"
    terms = ("clearance", "com_rise")

    def __init__(self, radius: float) -> None:
        self.radius = radius

    def score(self, trajectory: MassSpringTrajectory) -> tuple[float, dict[str, float]]:
        heights = trajectory.positions[:, :, 2]
        clearance = float(heights.min(axis=1).max() - self.radius)
        com_z = trajectory.com[:, 2]
        rise = float(com_z.max() - com_z[0])
        return clearance + 0.1 * rise, {"clearance": clearance, "com_rise": rise}

    def running(self) -> RunningJump:
        return RunningJump(self)


class RunningJump(RunningScore):
    """:meth:`Jump.score` of a mass-spring motion as it grows: the highest lowest mass and the
    highest centre of mass so far, from the frames not read yet (the same floats: maxima of
    the same per-frame values)."""

    def __init__(self, task: Jump) -> None:
        self.radius, self.frames = task.radius, 0

    def score(self, motion) -> tuple[float, dict[str, float]]:
        trajectory = motion.trajectory()
        new = trajectory.positions[self.frames:]
        if len(new):
            lowest = new[:, :, 2].min(axis=1).max()
            com_z = (np.einsum("npi,p->ni", new, trajectory.masses) / trajectory.masses.sum())[:, 2]
            if self.frames == 0:
                self.lowest, self.com_start, self.com_top = lowest, com_z[0], com_z.max()
            else:
                self.lowest, self.com_top = max(self.lowest, lowest), max(self.com_top, com_z.max())
            self.frames += len(new)
        clearance, rise = float(self.lowest - self.radius), float(self.com_top - self.com_start)
        return clearance + 0.1 * rise, {"clearance": clearance, "com_rise": rise}


class Tumble(Task):
    """Travel by rolling over.

    fitness = d x min(1, roll / (pi/2 x d / side)), with d the horizontal distance of the centre of
    mass from start to end (m, any direction) and roll the signed rotation (rad) accumulated about
    the horizontal axis perpendicular to that direction. A cube that rolls face over face turns
    pi/2 for every side length travelled, so pure rolling scores the full distance, sliding
    scores nothing, and wobbling back and forth cancels out.
    """

    name = "tumble"
    terms = ("distance", "roll", "rolling_factor")

    def __init__(self, reference: np.ndarray, side: float) -> None:
        self.reference, self.side = reference, side

    def score(self, trajectory: MassSpringTrajectory) -> tuple[float, dict[str, float]]:
        com = trajectory.com
        travel = com[-1, :2] - com[0, :2]
        distance = float(np.hypot(*travel))
        steps = trajectory.rotation_steps(self.reference)
        if distance > 0:
            axis = np.array([-travel[1], travel[0], 0.0]) / distance  # z x direction of travel
            roll = float((steps @ axis).sum())
            factor = float(np.clip(roll / (0.5 * np.pi * distance / self.side), 0.0, 1.0))
        else:
            roll, factor = 0.0, 0.0
        return distance * factor, {"distance": distance, "roll": roll, "rolling_factor": factor}


class Shuffle(Task):
    """Travel while staying upright.

    fitness = horizontal distance of the centre of mass from the start (m, any direction) at the
    first moment the body tilts more than ``max_tilt`` (30 degrees) from upright, or at the end if
    he never does. Travel made after tipping over does not count.
    """

    name = "shuffle"
    terms = ("distance", "max_tilt_deg", "upright_seconds")

    def __init__(self, reference: np.ndarray, max_tilt_deg: float = 30.0) -> None:
        self.reference, self.max_tilt = reference, np.radians(max_tilt_deg)

    def score(self, trajectory: MassSpringTrajectory) -> tuple[float, dict[str, float]]:
        until, tilt = upright_until(trajectory, self.reference, self.max_tilt)
        com = trajectory.com
        distance = float(np.hypot(*(com[until, :2] - com[0, :2])))
        return distance, {
            "distance": distance,
            "max_tilt_deg": float(np.degrees(tilt.max())),
            "upright_seconds": until * trajectory.time_step,
        }


class Crawl(Task):
    """Travel forward along the body's length while staying upright (a worm's crawl).

    fitness = forward - 0.5 x |sideways|: the centre of mass's travel (m) along the lattice's
    long axis at rest (x) and across it, measured at the first moment the body tilts more than
    ``max_tilt`` (30 degrees) from upright, or at the end if it never does. Rolling over or
    sliding sideways does not count.
    """

    name = "crawl"
    terms = ("forward", "sideways", "max_tilt_deg", "upright_seconds")

    def __init__(self, reference: np.ndarray, max_tilt_deg: float = 30.0) -> None:
        self.reference, self.max_tilt = reference, np.radians(max_tilt_deg)

    def score(self, trajectory: MassSpringTrajectory) -> tuple[float, dict[str, float]]:
        until, tilt = upright_until(trajectory, self.reference, self.max_tilt)
        forward, sideways = trajectory.com[until, :2] - trajectory.com[0, :2]
        return float(forward - 0.5 * abs(sideways)), {
            "forward": float(forward),
            "sideways": float(sideways),
            "max_tilt_deg": float(np.degrees(tilt.max())),
            "upright_seconds": until * trajectory.time_step,
        }
