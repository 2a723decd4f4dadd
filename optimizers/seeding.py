"""Imitation seeding: a sensor BSR controller that starts from what a time-based one does.

A time-based controller that moves a figure well says which postures to take and when, by the
clock; a sensor controller has to tell when from its senses. :func:`seed_from_time` turns the
first into the second, as a starting point (``x0``) for a search on the sensor env:

1. **Record**: play the time-based controller on the sensor env's figure, reading the filtered
   senses at the sensor controller's rate, and note which time rule is active at each reading.
2. **Responses**: one sensor rule per time rule that is ever active, in the order they take over,
   whose targets are the commanded angles its windows reached at their ends on average (the
   posture it really takes, as its own time constant shaped it: the sensor controller's lag is
   fixed). One more rule, the *start* rule, fires on a small box (+-``START_BOX``) around the
   first sense point with the first posture, so the figure does not wait at rest for a stimulus.
   Rules left over never fire (a zero-width box at 0), so the search's relevance heuristic may
   put them to use.
3. **Stimuli**, by a deterministic greedy search on the sensor env's own fitness: every stimulus
   starts as the full box. A move either bounds one more sense of one rule at the value it had when
   that rule took over in the recording (from below if the sense was rising then, from above if
   falling), drops a bound, or shifts one by one of ``SHIFTS``; a move is kept when it raises the
   fitness. Rounds over every rule repeat until one improves nothing or ``max_evaluations`` are spent.

Used for Bob the Biped (studies/paper_reproduction/README.md): his walking time-based controller, turned into
a sensor seed, is what let the sensor search find a walk.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import gymnasium as gym
import numpy as np

from bsr_gym.controllers.sensor_bsr import SensorBSR, SensorRule, steps_per_control

START_BOX = 0.05  # half-width of the start rule's box, in normalized sense units
SHIFTS = (-0.2, -0.08, -0.03, 0.03, 0.08, 0.2)  # moves of one bound, normalized sense units
_NEVER = 0.0  # unused rules: a zero-width box here, which no sense point hits in every sense at once


@dataclass(frozen=True)
class TimeRecording:
    """Senses read while a time-based controller moved the figure, at the sensor controller's rate."""

    senses: np.ndarray  # (n, S) filtered, normalized
    rule: np.ndarray  # (n,) the time rule active at each reading
    commands: np.ndarray  # (n, J) the commanded angles at each reading


@dataclass(frozen=True)
class Bound:
    """One sense bounded in a stimulus (normalized units); the other senses span [-1, 1]."""

    sense: int
    low: float
    high: float


@dataclass
class Seed:
    """What :func:`seed_from_time` found: the vector, its fitness and how it was reached."""

    x: np.ndarray
    fitness: float
    info: dict
    evaluations: int
    seconds: float
    time_rules: list[int]  # the time rule behind each sensor rule after the start rule
    stimuli: list[list[Bound]] = field(default_factory=list)
    sense_names: tuple[str, ...] = ()

    def describe(self) -> list[str]:
        """One line per rule: the time rule it imitates and its bounded senses (normalized units)."""
        names = self.sense_names
        return [f"rule {i + 1} (time rule {k}): " + (", ".join(f"{b.low:.2f} <= {names[b.sense]} <= {b.high:.2f}"
                                                              for b in bounds) or "always")
                for i, (k, bounds) in enumerate(zip(self.time_rules, self.stimuli))]

    def as_dict(self) -> dict:
        """What a seed file holds (``bsr-gym train --x0`` reads its ``x``)."""
        return {"fitness": self.fitness, "evaluations": self.evaluations, "seconds": round(self.seconds, 1),
                "rules": self.describe(), "x": self.x.tolist()}


def record_time_motion(sensor_env, time_controller) -> TimeRecording:
    """Play ``time_controller`` (a decoded :class:`TimeBSR`) on ``sensor_env``'s figure and read its senses."""
    env = sensor_env.unwrapped
    dt = env.world.config.time_step
    every = steps_per_control(dt)
    commands = time_controller.angle_commands(env.n_steps, dt, env.start_state.command)
    active = time_controller.active_rule(np.arange(env.n_steps) * dt)
    senses, rows = env.senses, []
    senses.reset()
    senses.set_period(every * dt)

    def play(i: int, angles) -> np.ndarray:
        if i % every == 0:
            rows.append((senses.read(angles()).copy(), active[i], commands[i]))
        return commands[i]

    env.body.simulate(None, env.start_state, policy=play, n_steps=env.n_steps)
    s, r, c = zip(*rows)
    return TimeRecording(np.array(s), np.array(r), np.array(c))


def _windows(rule: np.ndarray) -> list[tuple[int, int, int]]:
    """(rule, first, end) of every run of readings under one rule."""
    starts = np.flatnonzero(np.diff(rule, prepend=-1))
    return [(int(rule[a]), int(a), int(b)) for a, b in zip(starts, np.append(starts[1:], len(rule)))]


def _onset_bound(recording: TimeRecording, windows, k: int, sense: int) -> Bound:
    """Bound ``sense`` at the value it crossed when time rule ``k`` took over."""
    s = recording.senses
    onsets = [a for r, a, _ in windows if r == k and a >= 2] or [a for r, a, _ in windows if r == k]
    values = s[onsets, sense]
    rising = np.median([s[a, sense] - s[max(a - 2, 0), sense] for a in onsets]) >= 0
    return Bound(sense, float(values.min()), 1.0) if rising else Bound(sense, -1.0, float(values.max()))


def _moves(bounds: list[Bound], onset: Callable[[int], Bound], n_senses: int):
    """Every stimulus one move away: one more bounded sense, one bound dropped, or one shifted."""
    bounded = {b.sense for b in bounds}
    for sense in range(n_senses):
        if sense not in bounded:
            yield bounds + [onset(sense)]
    for i, b in enumerate(bounds):
        rest = bounds[:i] + bounds[i + 1:]
        yield rest
        for shift in SHIFTS:
            if b.low > -1.0:
                yield rest[:i] + [Bound(b.sense, float(np.clip(b.low + shift, -1, b.high)), b.high)] + rest[i:]
            if b.high < 1.0:
                yield rest[:i] + [Bound(b.sense, b.low, float(np.clip(b.high + shift, b.low, 1)))] + rest[i:]


def seed_from_time(env_id: str, time_x: np.ndarray, env_kwargs: dict | None = None, max_evaluations: int = 3000,
                   progress: Callable[[str], None] | None = None) -> Seed:
    """A sensor-BSR vector for ``env_id`` (its sensor controller) imitating the time-based ``time_x``.

    ``time_x`` is a vector of the same env with ``controller="time"`` (and the same other
    ``env_kwargs``); a ``prelude`` in them is of sensor controllers, and the time-based motion is
    imitated from where they leave the figure. Deterministic: the same inputs give the same seed,
    bit for bit.
    """
    kwargs = {k: v for k, v in (env_kwargs or {}).items() if k != "controller"}
    sensor_env = gym.make(env_id, **kwargs, controller="sensor").unwrapped
    # a prelude (sensor controllers: where the sensor segments before left the figure) is the sensor
    # env's; the time-based env only decodes time_x
    time_env = gym.make(env_id, **{k: v for k, v in kwargs.items() if k != "prelude"}, controller="time").unwrapped
    try:
        time_controller = time_env.genome.decode(time_env.validate(time_x))
        recording = record_time_motion(sensor_env, time_controller)
        return _greedy_stimuli(sensor_env, recording, max_evaluations, progress)
    finally:
        sensor_env.close()
        time_env.close()


def _greedy_stimuli(env, recording: TimeRecording, max_evaluations: int, progress) -> Seed:
    started = time.perf_counter()
    genome, n_senses = env.genome, recording.senses.shape[1]
    windows = _windows(recording.rule)
    order = list(dict.fromkeys(r for r, _, _ in windows))  # time rules in the order they take over
    if len(order) + 1 > genome.n_rules:
        raise ValueError(f"the time-based motion uses {len(order)} rules; a sensor seed needs {len(order) + 1} "
                         f"but the env's controller has {genome.n_rules} (pass n_rules=)")
    postures = [tuple(recording.commands[[b - 1 for r, _, b in windows if r == k]].mean(axis=0)) for k in order]
    first = recording.senses[0]
    start = SensorRule(tuple(np.clip(first - START_BOX, -1, 1)), tuple(np.clip(first + START_BOX, -1, 1)), postures[0])
    never = SensorRule((_NEVER,) * n_senses, (_NEVER,) * n_senses, (0.0,) * len(genome.limits))

    def encode(stimuli: list[list[Bound]]) -> np.ndarray:
        rules = [start]
        for posture, bounds in zip(postures, stimuli):
            low, high = np.full(n_senses, -1.0), np.full(n_senses, 1.0)
            for b in bounds:
                low[b.sense], high[b.sense] = b.low, b.high
            rules.append(SensorRule(tuple(low), tuple(high), posture))
        return genome.encode(SensorBSR(tuple(rules + [never] * (genome.n_rules - len(rules)))))

    stimuli: list[list[Bound]] = [[] for _ in order]
    best, best_info = env.evaluate(encode(stimuli))
    evaluations = 1
    improved = True
    while improved and evaluations < max_evaluations:
        improved = False
        for r, k in enumerate(order):
            for bounds in _moves(stimuli[r], lambda sense: _onset_bound(recording, windows, k, sense), n_senses):
                if evaluations >= max_evaluations:
                    break
                trial = stimuli[:r] + [bounds] + stimuli[r + 1:]
                fitness, info = env.evaluate(encode(trial))
                evaluations += 1
                if fitness > best:
                    best, best_info, stimuli, improved = fitness, info, trial, True
            if progress is not None:
                progress(f"seed: {evaluations} evaluations, fitness {best:.4f}")
    return Seed(encode(stimuli), float(best), best_info, evaluations, time.perf_counter() - started, order, stimuli,
                tuple(env.senses.names))
