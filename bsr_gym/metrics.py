"""What a motion achieved, measured from the simulated state, and the bars it must pass.

:func:`motion_report` replays a controller on its env and returns the fitness, the motion
metrics and one check per bar of its task (:mod:`bsr_gym.tasks`: the seed paper's results, as docs/results.md
states them). The metrics come from the env's ``info`` (distances, turn, uprightness, falls,
clearance, tilt) and, for footfalls, from the figure's poses recorded every 2 physics steps.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from bsr_gym.envs.articulated import ArticulatedEnv
from bsr_gym.registry import Registry
from bsr_gym.tasks import task_entry
from bsr_gym.tasks.bars import Bar, body_length  # noqa: F401 (re-exported)

from bsr_gym.tasks.articulated import headings
from bsr_gym.tasks.footfalls import FOOT_DOWN, FOOT_UP, STEP_AHEAD, Footfall, alternating_forward_steps, footfalls, sliding  # noqa: F401 (re-exported)

_POSE_EVERY = 2  # physics steps between recorded poses for footfall analysis


def _soles(body, trajectory) -> tuple[np.ndarray, np.ndarray]:
    """(heights (n, feet) above the ground under each foot, positions (n, feet, 3)) of the feet's
    soles in a motion's recorded poses."""
    positions = body.soles_in(trajectory.poses)
    return positions[:, :, 2] - body.world.terrain.height_at(positions[:, :, :2]), positions


def foot_events(body, trajectory, pose_dt: float) -> tuple[list[Footfall], int]:
    """Footfalls and the longest run of alternating forward footfalls of a motion whose poses were
    recorded every ``pose_dt`` s; foot heights are measured from the ground under each foot."""
    heights, positions = _soles(body, trajectory)
    events = footfalls(heights, positions, np.arange(len(positions)) * pose_dt)
    yaw = float(headings(np.array([trajectory.poses[0][1]]))[0])  # heading at the start
    return events, alternating_forward_steps(events, positions[0], np.array([np.cos(yaw), np.sin(yaw)]))


def figure_of(env: gym.Env) -> ArticulatedEnv | None:
    """The articulated one-step env that simulates ``env``'s motions (unwrapped): itself, a per-step
    twin's (its ``motion_env``) or a policy-search env's twin's; None for a mass-spring figure."""
    env = getattr(env, "twin", env)  # a policy-search env plays its twin
    env = getattr(env, "motion_env", env)  # a twin steps its one-step env's body
    return env if isinstance(env, ArticulatedEnv) else None


def foot_metrics(figure: ArticulatedEnv, trajectory) -> dict[str, float]:
    """Footfall counts and foot sliding of a motion of ``figure`` that recorded poses (its
    ``record_poses``); its feet are those its character file names."""
    events, steps = foot_events(figure.body, trajectory, figure.record_poses * figure.world.config.time_step)
    return {"footfalls": float(len(events)), "alternating_forward_footfalls": float(steps),
            "foot_slide": sliding(*_soles(figure.body, trajectory))}


def bars_of(env_id: str, bars: str = "paper") -> list[Bar]:
    """The bars an env's motion must pass: its task's (``bars="paper"``, the seed paper's results)
    or its task's ``robust_bars`` (``"robust"``: gaits that keep going, 20 s and held-out pushes)."""
    return list(getattr(task_entry(gym.spec(env_id).kwargs["task"]), BAR_SETS.lookup(bars)))


BAR_SETS = Registry("bar set", {"paper": "bars", "robust": "robust_bars"})  # bar set -> the task attribute holding it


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

    def metric_lines(self) -> list[str]:
        """Every metric measured, by name, one a line."""
        return [f"  {name}: {value:.4g}" for name, value in sorted(self.metrics.items())]


def recording_poses(env: gym.Env) -> ArticulatedEnv | None:
    """The articulated figure of ``env`` (:func:`figure_of`), set to record the poses its feet are
    measured from (read at every motion's start; recording changes no result); None for a mass-spring figure."""
    figure = figure_of(env.unwrapped)
    if figure is not None:
        figure.record_poses = _POSE_EVERY
    return figure


def measured(info: dict, figure: ArticulatedEnv | None, trajectory) -> dict[str, float]:
    """Every metric of a motion: the task's terms (the ``info`` of its last step) and, for an
    articulated ``figure`` (poses recorded, :func:`recording_poses`), footfalls, feet sliding, drift,
    turn and body length from its ``trajectory``."""
    metrics = {k: float(v) for k, v in info.items() if np.ndim(v) == 0 and isinstance(v, (int, float, np.number, bool))}
    if figure is not None and "forward" in metrics:  # a diverged motion's last step has no terms
        metrics.update(foot_metrics(figure, trajectory))
        metrics["foot_slide_per_forward"] = metrics["foot_slide"] / max(metrics["forward"], 1e-9)
        metrics["drift_ratio"] = metrics["sideways"] / max(metrics["forward"], 1e-9)
        # against the turn task's own target (Turn(target_deg=...)); the paper's 90 for other tasks
        metrics["turn_error_deg"] = abs(metrics["turn_deg"] - getattr(figure.task, "target", 90.0))
        metrics["abs_turn_deg"] = abs(metrics["turn_deg"])
        metrics["body_length"] = body_length(figure.character)
        metrics["body_length_with_tail"] = body_length(figure.character, with_tail=True)
    if "rolling_factor" in metrics:
        metrics["rolled_distance"] = metrics["distance"] * metrics["rolling_factor"]
    return metrics


def motion_report(env_id: str, x: np.ndarray, env_kwargs: dict | None = None, bars: str = "paper") -> MotionReport:
    """Replay controller ``x`` on ``env_id`` and measure the motion (footfalls too, for bipeds),
    checked against the ``bars`` set: ``"paper"`` (the task's ``bars``) or ``"robust"`` (its ``robust_bars``,
    which also plays the held-out flat set)."""
    env = gym.make(env_id, **(env_kwargs or {}))
    figure = recording_poses(env)
    env.reset(seed=0)
    _, fitness, _, _, info = env.step(np.asarray(x, float))
    metrics = measured(info, figure, env.unwrapped.last_trajectory if figure else None)
    report = MotionReport(env_id, float(fitness), metrics)
    bar_set = BAR_SETS.lookup(bars)
    # the task played, as overridden; a neural policy's motion (a policy-search env) has no bars here
    chosen = [] if getattr(env.unwrapped, "policy_kind", None) else list(getattr(task_entry(env.unwrapped.task.name), bar_set))
    if any(bar.metric == "held_out_survival" for bar in chosen):
        from bsr_gym.robustness import robustness_report

        metrics["held_out_survival"] = robustness_report(env_id, x, env_kwargs, "flat", footfalls=False).survival_rate
    for bar in chosen:
        ok, value = bar.check(metrics, env.unwrapped)
        report.checks.append((bar.says, ok, metrics[bar.metric], value))
    env.close()
    return report
