"""What a motion achieved, measured from the simulated state, and the bars it must pass.

:func:`motion_report` replays a controller on its env and returns the fitness, the motion
metrics and one check per bar of :data:`BARS` (the seed paper's results, as docs/reproduction.md
states them). The metrics come from the env's ``info`` (distances, turn, uprightness, falls,
clearance, tilt) and, for footfalls, from the figure's poses recorded every 2 physics steps.
"""
from __future__ import annotations

import operator
from dataclasses import dataclass, field
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from bsr_gym.tasks.articulated import headings
from bsr_gym.tasks.footfalls import FOOT_DOWN, FOOT_UP, STEP_AHEAD, Footfall, alternating_forward_steps, footfalls  # noqa: F401 (re-exported)

_POSE_EVERY = 2  # physics steps between recorded poses for footfall analysis


def body_length(spec, with_tail: bool = False) -> float:
    """Head-and-body length (m): nose to rump along the heading (x) in the rest pose, the tail
    left out as zoologists measure it (Rex 0.75 m; with his tail, ``with_tail=True``, 1.05 m)."""
    xs = [x for rod in spec.rods if with_tail or rod.name != "tail" for x in (rod.start[0], rod.end[0])]
    return float(max(xs) - min(xs))


def foot_events(body, trajectory, pose_dt: float) -> tuple[list[Footfall], int]:
    """Footfalls and the longest run of alternating forward footfalls of a motion whose poses were
    recorded every ``pose_dt`` s; foot heights are measured from the ground under each foot."""
    spec = body.spec
    positions = np.array([body.contact_positions(*pose)[spec.feet] for pose in trajectory.poses])
    heights = positions[:, :, 2] - spec.contact_radius - body.world.terrain.height_at(positions[:, :, :2])
    events = footfalls(heights, positions, np.arange(len(positions)) * pose_dt)
    yaw = float(headings(np.array([trajectory.poses[0][1]]))[0])  # heading at the start
    return events, alternating_forward_steps(events, positions[0], np.array([np.cos(yaw), np.sin(yaw)]))


def foot_metrics(env) -> dict[str, float]:
    """Footfall counts of the last motion of an :class:`ArticulatedEnv` that recorded poses
    (``record_poses``); its feet are the contact points at the far end of its shin rods."""
    events, steps = foot_events(env.body, env.last_trajectory, env.record_poses * env.world.config.time_step)
    return {"footfalls": float(len(events)), "alternating_forward_footfalls": float(steps)}


@dataclass(frozen=True)
class Bar:
    """One threshold: ``metric op value`` (value may depend on the character, e.g. body lengths)."""

    metric: str
    op: str  # ">=", "<=", "<", ">", "=="
    value: Callable[[Any], float] | float
    says: str

    def check(self, metrics: dict[str, float], env) -> tuple[bool, float]:
        bar = self.value(env) if callable(self.value) else float(self.value)
        ops = {">=": operator.ge, "<=": operator.le, "<": operator.lt, ">": operator.gt, "==": operator.eq}
        return bool(ops[self.op](metrics[self.metric], bar)), bar


def _lengths(n: float) -> Callable:
    return lambda env: n * body_length(env.character)


_UPRIGHT = Bar("fell", "==", 0.0, "no fall")
_WALK = [Bar("forward", ">=", _lengths(2), "forward at least 2 body lengths"),
         Bar("drift_ratio", "<", 0.25, "sideways drift under a quarter of the forward distance"), _UPRIGHT]
BARS: dict[str, list[Bar]] = {
    "BSR/MrJelloJump-v0": [Bar("clearance", ">=", 0.25, "lowest mass clears the ground by half a side length")],
    "BSR/MrJelloTumble-v0": [Bar("distance", ">=", 1.5, "travels at least 3 side lengths"),
                             Bar("rolled_distance", ">=", 1.5, "and all of it by rolling over (rolling factor x distance)")],
    "BSR/MrJelloShuffle-v0": [Bar("distance", ">=", 0.5, "travels at least 1 side length"),
                              Bar("max_tilt_deg", "<=", 30.0, "never tilting past 30 degrees")],
    "BSR/CujoBound-v0": [Bar("forward", ">=", _lengths(3), "forward at least 3 body lengths"),
                         Bar("min_up", ">", 0.5, "up vector's vertical component above 0.5 throughout")],
    "BSR/RexWalk-v0": _WALK,
    "BSR/RexTurn-v0": [Bar("turn_error_deg", "<=", 15.0, "turns 90 degrees to within 15"), _UPRIGHT],
    "BSR/BobBiped-v0": [Bar("alternating_forward_footfalls", ">=", 6.0, "at least 6 alternating footfalls forward"),
                        _UPRIGHT, Bar("abs_turn_deg", "<", 20.0, "net heading change under 20 degrees")],
}


# Gaits that keep going: the nominal start played for 20 s (env_kwargs {"horizon": 20.0}), and the
# share of the held-out flat set (bsr_gym.robustness) survived for its 20 s
_HELD_OUT = Bar("held_out_survival", ">=", 0.5, "survives 20 s in at least half of the held-out flat set")
ROBUST_BARS: dict[str, list[Bar]] = {
    "BSR/RexWalk-v0": [Bar("forward", ">=", _lengths(8), "walks at least 8 body lengths in 20 s"),
                       Bar("drift_ratio", "<", 0.25, "sideways drift under a quarter of the forward distance"),
                       _UPRIGHT, _HELD_OUT],
    "BSR/CujoBound-v0": [Bar("min_up", ">", 0.5, "never tipping: up vector's vertical component above 0.5 for 20 s"),
                         _UPRIGHT, _HELD_OUT],
    "BSR/BobBiped-v0": [Bar("alternating_forward_footfalls", ">=", 40.0, "at least 40 alternating footfalls forward"),
                        _UPRIGHT, Bar("abs_turn_deg", "<", 20.0, "net heading change under 20 degrees"),
                        Bar("drift_ratio", "<", 0.25, "sideways drift under a quarter of the forward distance"), _HELD_OUT],
}
BAR_SETS = {"paper": BARS, "robust": ROBUST_BARS}


@dataclass
class MotionReport:
    """A controller's fitness, motion metrics and checks against the bars of its env."""

    env_id: str
    fitness: float
    metrics: dict[str, float]
    checks: list[tuple[str, bool, float, float]] = field(default_factory=list)  # (says, passed, value, bar)

    @property
    def passed(self) -> bool:
        return all(ok for _, ok, _, _ in self.checks)

    def lines(self) -> list[str]:
        return [f"  [{'x' if ok else ' '}] {says}: {value:.3f} (bar {bar:.3f})" for says, ok, value, bar in self.checks]


def motion_report(env_id: str, x: np.ndarray, env_kwargs: dict | None = None, bars: str = "paper") -> MotionReport:
    """Replay controller ``x`` on ``env_id`` and measure the motion (footfalls too, for bipeds),
    checked against the ``bars`` set: ``"paper"`` (:data:`BARS`) or ``"robust"`` (:data:`ROBUST_BARS`,
    which also plays the held-out flat set)."""
    env = gym.make(env_id, **(env_kwargs or {}))
    articulated = hasattr(env.unwrapped, "character")
    if articulated:
        env.unwrapped.record_poses = _POSE_EVERY  # read at every evaluation; recording changes no result
    env.reset(seed=0)
    _, fitness, _, _, info = env.step(np.asarray(x, float))
    metrics = {k: float(v) for k, v in info.items() if np.ndim(v) == 0 and isinstance(v, (int, float, np.number, bool))}
    if articulated:
        metrics.update(foot_metrics(env.unwrapped))
        metrics["drift_ratio"] = metrics["sideways"] / max(metrics["forward"], 1e-9)
        metrics["turn_error_deg"] = abs(metrics["turn_deg"] - 90.0)
        metrics["abs_turn_deg"] = abs(metrics["turn_deg"])
        metrics["body_length"] = body_length(env.unwrapped.character)
        metrics["body_length_with_tail"] = body_length(env.unwrapped.character, with_tail=True)
    if "rolling_factor" in metrics:
        metrics["rolled_distance"] = metrics["distance"] * metrics["rolling_factor"]
    report = MotionReport(env_id, float(fitness), metrics)
    chosen = BAR_SETS[bars].get(env_id, [])
    if any(bar.metric == "held_out_survival" for bar in chosen):
        from bsr_gym.robustness import robustness_report

        metrics["held_out_survival"] = robustness_report(env_id, x, env_kwargs, "flat").survival_rate
    for bar in chosen:
        ok, value = bar.check(metrics, env.unwrapped)
        report.checks.append((bar.says, ok, metrics[bar.metric], value))
    env.close()
    return report
