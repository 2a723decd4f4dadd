"""The task registry: every task by name, what figures it takes, how it is made and its bars.

An env looks its task up here (``ArticulatedEnv(task="walk")``, ``MassSpringEnv(task="crawl")``);
:func:`bsr_gym.metrics.motion_report` checks a motion against the bars listed here. Adding a
task is one class in this package and one entry below; its ``running()`` (optional, see
:class:`bsr_gym.tasks.base.RunningScore`) lets a per-step twin score it a sample at a time.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from functools import partial
from typing import Any, Callable

from bsr_gym.registry import Registry
from bsr_gym.tasks.articulated import Locomotion, Turn
from bsr_gym.tasks.bars import HELD_OUT, NO_DRIFT, UPRIGHT, Bar, lengths, sides
from bsr_gym.tasks.base import Task
from bsr_gym.tasks.mass_spring import Crawl, Jump, Shuffle, Tumble


@dataclass(frozen=True)
class TaskEntry:
    """A registered task. ``make(**options)`` for figures of rods or URDF robots (``figure=
    "articulated"``; the env's ``task_options`` are the options), ``make(spec)`` for lattices
    (``figure="mass_spring"``)."""

    figure: str
    make: Callable[..., Task]
    bars: tuple[Bar, ...]  # the seed paper's result for this task (docs/results.md)
    robust_bars: tuple[Bar, ...] = ()  # a 20 s gait that survives held-out pushes (bsr_gym.robustness)


TASKS: Registry = Registry("task", {
    "bound": TaskEntry(
        "articulated", partial(Locomotion, "bound", fall_penalty=0.0),
        (Bar("forward", ">=", lengths(3), "forward at least 3 body lengths"),
         Bar("min_up", ">", 0.5, "up vector's vertical component above 0.5 throughout")),
        (Bar("min_up", ">", 0.5, "never tipping: up vector's vertical component above 0.5 for 20 s"), UPRIGHT, HELD_OUT)),
    "walk": TaskEntry(
        "articulated", partial(Locomotion, "walk", side_weight=0.5, fall_penalty=1.0),
        (Bar("forward", ">=", lengths(2), "forward at least 2 body lengths"), NO_DRIFT, UPRIGHT),
        (Bar("forward", ">=", lengths(8), "walks at least 8 body lengths in 20 s"), NO_DRIFT, UPRIGHT, HELD_OUT)),
    "turn": TaskEntry(
        "articulated", partial(Turn),
        (Bar("turn_error_deg", "<=", 15.0, "turns 90 degrees to within 15"), UPRIGHT)),
    "biped_walk": TaskEntry(
        "articulated", partial(Locomotion, "biped_walk", turn_weight=0.5, fall_penalty=1.0, alive_bonus=1.0,
                               forfeit_on_fall=True, step_bonus=0.5),
        (Bar("alternating_forward_footfalls", ">=", 6.0, "at least 6 alternating footfalls forward"), UPRIGHT,
         Bar("abs_turn_deg", "<", 20.0, "net heading change under 20 degrees")),
        (Bar("alternating_forward_footfalls", ">=", 40.0, "at least 40 alternating footfalls forward"), UPRIGHT,
         Bar("abs_turn_deg", "<", 20.0, "net heading change under 20 degrees"), NO_DRIFT, HELD_OUT)),
    "jump": TaskEntry(
        "mass_spring", lambda spec: Jump(spec.radius),
        (Bar("clearance", ">=", sides(0.5), "lowest mass clears the ground by half a side length"),)),
    "tumble": TaskEntry(
        "mass_spring", lambda spec: Tumble(spec.nodes, spec.side),
        (Bar("distance", ">=", sides(3), "travels at least 3 side lengths"),
         Bar("rolled_distance", ">=", sides(3), "and all of it by rolling over (rolling factor x distance)"))),
    "shuffle": TaskEntry(
        "mass_spring", lambda spec: Shuffle(spec.nodes),
        (Bar("distance", ">=", sides(1), "travels at least 1 side length"),
         Bar("max_tilt_deg", "<=", 30.0, "never tilting past 30 degrees"))),
    "crawl": TaskEntry(
        "mass_spring", lambda spec: Crawl(spec.nodes),
        (Bar("forward", ">=", lengths(2), "crawls forward at least 2 body lengths"),
         Bar("max_tilt_deg", "<=", 30.0, "never tilting past 30 degrees"))),
})


def task_entry(name: str, figure: str | None = None) -> TaskEntry:
    """The registered task ``name`` (for ``figure`` "articulated" or "mass_spring", if given)."""
    return TASKS.lookup(name, among=None if figure is None else (lambda entry: entry.figure == figure))


def make_task(name: str, options: dict[str, Any] | None = None) -> Task:
    """An articulated task with its defaults overridden by ``options`` (e.g. ``{"alive_bonus": 0.5}``)."""
    make = task_entry(name, "articulated").make
    try:
        return make(**(options or {}))
    except TypeError as error:
        valid = sorted(p for p in inspect.signature(make.func).parameters if p not in ("self", "name"))
        raise ValueError(f"task {name!r}: bad task_options {options!r} ({error}); valid names: {valid}") from None
