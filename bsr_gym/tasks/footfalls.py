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


def footfalls(heights: np.ndarray, positions: np.ndarray, times: np.ndarray) -> list[Footfall]:
    """Landings of each foot: ``heights`` (n, feet) above resting height, ``positions`` (n, feet, 3).

    Hysteresis: a foot is up once it rises above ``FOOT_UP`` and lands when it comes back below
    ``FOOT_DOWN``, so contact chatter is not counted as steps.
    """
    down = heights[0] < FOOT_UP
    events = []
    for k in range(1, len(times)):
        for foot in range(heights.shape[1]):
            if down[foot] and heights[k, foot] > FOOT_UP:
                down[foot] = False
            elif not down[foot] and heights[k, foot] < FOOT_DOWN:
                down[foot] = True
                events.append(Footfall(float(times[k]), foot, positions[k, foot].copy()))
    return events


def alternating_forward_steps(events: list[Footfall], start: np.ndarray, heading: np.ndarray) -> int:
    """The longest run of footfalls that alternate feet, each landing ``STEP_AHEAD`` or more
    ahead (along ``heading``) of where that foot last stood (``start``: (feet, 3) at the start)."""
    last = {foot: np.asarray(p) for foot, p in enumerate(start)}
    run = best = 0
    previous_foot = None
    for event in events:
        ahead = float((event.position - last[event.foot])[:2] @ heading) >= STEP_AHEAD
        last[event.foot] = event.position
        if ahead and event.foot != previous_foot:
            run += 1
        else:
            run = 1 if ahead else 0
        previous_foot = event.foot if ahead else None
        best = max(best, run)
    return best
