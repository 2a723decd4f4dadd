"""Pushes of a scenario as what to do to an articulated figure before given physics steps.

The simulation loop (:class:`bsr_gym.sim.articulated.ArticulatedMotion`, or MuJoCo's) looks up
the step it is about to take in the dict :func:`push_schedule` returns; steps without a push cost
one dict lookup. What a push does to the figure is the body's own (``change_velocity``,
``apply_force``), so the schedule serves every engine.
"""
from __future__ import annotations

from typing import Callable


def push_schedule(body, pushes, dt: float) -> dict[int, Callable[[], None]]:
    """Physics step -> what to do to the figure just before that step, for a scenario's pushes:
    a velocity change of the whole figure (the root's velocity; the links follow through the
    joint tree), or a force on the root's centre of mass at every step of its duration."""
    actions: dict[int, list[Callable[[], None]]] = {}

    def change_velocity(dv: tuple) -> Callable[[], None]:
        return lambda: body.change_velocity(dv)

    def apply_force(force: tuple) -> Callable[[], None]:
        return lambda: body.apply_force(force)

    for push in pushes:
        first = int(round(push.time / dt))
        if any(push.velocity):
            actions.setdefault(first, []).append(change_velocity(push.velocity))
        if any(push.force):
            kick = apply_force(push.force)
            for k in range(first, first + max(1, int(round(push.duration / dt)))):
                actions.setdefault(k, []).append(kick)

    def run_all(kicks: list) -> Callable[[], None]:
        if len(kicks) == 1:
            return kicks[0]

        def kick_all() -> None:
            for kick in kicks:
                kick()
        return kick_all

    return {k: run_all(v) for k, v in actions.items()}
