"""Footfalls: when each foot lands and where, and the longest run of alternating steps forward.

Shared by the biped's fitness (feet sampled every 10 physics steps in the simulation loop) and
:mod:`bsr_gym.metrics` (feet of poses recorded every 2 steps), so both count steps the same way.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FOOT_DOWN, FOOT_UP = 0.005, 0.02  # m above resting height: a foot lands below the first after rising above the second
STEP_AHEAD = 0.05  # m a footfall must land ahead of that foot's last footfall to count as a step forward


@dataclass(frozen=True)
class Footfall:
    time: float  # s
    foot: int  # index among the feet
    position: np.ndarray  # world (3,)


class Landings:
    """Footfalls found a sample at a time, with hysteresis: a foot is up once it rises above
    ``FOOT_UP`` and lands when it comes back below ``FOOT_DOWN``, so contact chatter is not
    counted as steps. ``first_heights``: (feet,) at the first sample."""

    def __init__(self, first_heights: np.ndarray) -> None:
        self.down = np.asarray(first_heights) < FOOT_UP

    def add(self, time: float, heights: np.ndarray, positions: np.ndarray) -> list[Footfall]:
        """The feet that land at this sample: ``heights`` (feet,), ``positions`` (feet, 3)."""
        down, events = self.down, []
        for foot in range(len(heights)):
            if down[foot] and heights[foot] > FOOT_UP:
                down[foot] = False
            elif not down[foot] and heights[foot] < FOOT_DOWN:
                down[foot] = True
                events.append(Footfall(float(time), foot, positions[foot].copy()))
        return events


class ForwardSteps:
    """The longest run of footfalls that alternate feet, each landing ``STEP_AHEAD`` or more
    ahead (along ``heading``) of where that foot last stood (``start``: (feet, 3) at the start),
    kept up a footfall at a time (``best``)."""

    def __init__(self, start: np.ndarray, heading: np.ndarray) -> None:
        self.last = {foot: np.asarray(p) for foot, p in enumerate(start)}
        self.heading, self.run, self.best, self.previous_foot = heading, 0, 0, None

    def add(self, event: Footfall) -> None:
        ahead = float((event.position - self.last[event.foot])[:2] @ self.heading) >= STEP_AHEAD
        self.last[event.foot] = event.position
        if ahead and event.foot != self.previous_foot:
            self.run += 1
        else:
            self.run = 1 if ahead else 0
        self.previous_foot = event.foot if ahead else None
        self.best = max(self.best, self.run)


def footfalls(heights: np.ndarray, positions: np.ndarray, times: np.ndarray) -> list[Footfall]:
    """Landings of each foot (:class:`Landings`): ``heights`` (n, feet) above resting height,
    ``positions`` (n, feet, 3)."""
    landings = Landings(heights[0])
    return [event for k in range(1, len(times)) for event in landings.add(times[k], heights[k], positions[k])]


def alternating_forward_steps(events: list[Footfall], start: np.ndarray, heading: np.ndarray) -> int:
    """:class:`ForwardSteps` of all of ``events``."""
    steps = ForwardSteps(start, heading)
    for event in events:
        steps.add(event)
    return steps.best


def sliding(heights: np.ndarray, positions: np.ndarray) -> float:
    """Metres the feet travel along the ground while down (below ``FOOT_DOWN`` at both ends of a
    sample interval): a gait that plants its feet slides little; one that skates or drags them, much.
    ``heights`` (n, feet) above resting height, ``positions`` (n, feet, 3)."""
    down = (heights[1:] < FOOT_DOWN) & (heights[:-1] < FOOT_DOWN)
    travel = np.linalg.norm(np.diff(positions[:, :, :2], axis=0), axis=2)
    return float(travel[down].sum())
