"""Success bars: what a motion must reach on a task to count as done (docs/results.md).

A bar is ``metric op value``; the value may scale with the figure (body lengths, a cube's side),
so a task's bars apply to any figure it takes. Every task class lists its own (``bars``, and
``robust_bars`` for 20 s gaits that must also survive held-out pushes).
"""
from __future__ import annotations

import functools
import json
import operator
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np


@dataclass(frozen=True)
class Bar:
    """One threshold: ``metric op value`` (value may depend on the env's figure, e.g. body lengths)."""

    metric: str
    op: str  # ">=", "<=", "<", ">", "=="
    value: Callable[[Any], float] | float
    says: str

    def check(self, metrics: dict[str, float], env) -> tuple[bool, float]:
        bar = self.value(env) if callable(self.value) else float(self.value)
        ops = {">=": operator.ge, "<=": operator.le, "<": operator.lt, ">": operator.gt, "==": operator.eq}
        return bool(ops[self.op](metrics[self.metric], bar)), bar


def body_length(spec, with_tail: bool = False) -> float:
    """Head-and-body length (m): nose to rump along the heading (x) in the rest pose, the tail
    left out as zoologists measure it (Rex 0.75 m; with his tail, ``with_tail=True``, 1.05 m).
    A URDF robot's is the length of its links' bounding box in the rest pose; a lattice's, of its
    masses along x."""
    from bsr_gym.characters import MassSpringSpec, UrdfSpec, spec_to_dict

    if isinstance(spec, UrdfSpec):
        return _robot_length(json.dumps(spec_to_dict(spec)))
    if isinstance(spec, MassSpringSpec):
        return float(np.ptp(np.asarray(spec.nodes)[:, 0]))
    xs = [x for rod in spec.rods if with_tail or rod.name != "tail" for x in (rod.start[0], rod.end[0])]
    return float(max(xs) - min(xs))


@functools.lru_cache(maxsize=None)
def _robot_length(document: str) -> float:
    import pybullet as p

    from bsr_gym.characters.files import spec_from_dict
    from bsr_gym.sim.urdf import UrdfBody
    from bsr_gym.sim.world import World

    world = World(visuals=False)
    try:
        body = UrdfBody(world, spec_from_dict(json.loads(document), "robot"))
        boxes = [p.getAABB(body.id, link, physicsClientId=world.client) for link in [-1, *body.rod_links]]
        return float(max(b[1][0] for b in boxes) - min(b[0][0] for b in boxes))
    finally:
        world.close()


def lengths(n: float) -> Callable:
    """A bar value of ``n`` body lengths of the env's figure."""
    return lambda env: n * body_length(env.character)


def sides(n: float) -> Callable:
    """A bar value of ``n`` side lengths of the env's lattice (Mr. Jello's cube: 0.5 m)."""
    return lambda env: n * env.character.side


UPRIGHT = Bar("fell", "==", 0.0, "no fall")
NO_DRIFT = Bar("drift_ratio", "<", 0.25, "sideways drift under a quarter of the forward distance")
# the share of the held-out flat set (bsr_gym.robustness) a 20 s gait survives
HELD_OUT = Bar("held_out_survival", ">=", 0.5, "survives 20 s in at least half of the held-out flat set")
