"""Does a gait keep going? The held-out robustness test, and scenario sets to train on.

The **held-out sets** are fixed, seeded and never trained on (:data:`HELD_OUT_SEED` is refused by
:func:`training_scenarios`): 24 scenarios of 20 s, each a start push of 0.05-0.35 m/s in a random
horizontal direction plus one push during the motion, a sudden change of 0.1-0.3 m/s of the
whole figure's velocity in a random horizontal direction at a random time between 2 s and 15 s.
``"flat"`` plays them on the plane, ``"bumpy"`` the same pushes on ground strewn with bumps up
to :data:`BUMPS` m (one pattern, :class:`bsr_gym.scenarios.Ground`; each start direction meets
other bumps).

:func:`robustness_report` plays a controller on a set, one scenario at a time, and measures
each motion from the simulated state (the poses every 2 physics steps, the centre of mass): did
it survive the 20 s or fall (when), forward distance and sideways drift along and across the way
the figure faced at the start, heading change, and alternating forward footfalls.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import gymnasium as gym
import numpy as np

from bsr_gym.scenarios import Ground, Push, Scenario

HELD_OUT_SEED = 1995  # the paper's year; no training set may use it
HELD_OUT_SIZE = 24
HORIZON = 20.0  # s
START_SPEEDS = (0.05, 0.35)  # m/s
PUSH_SPEEDS = (0.1, 0.3)  # m/s change of the centre of mass's velocity
PUSH_TIMES = (2.0, 15.0)  # s
BUMPS = 0.02  # m, the bumpy set's highest bump
SETS = ("flat", "bumpy")


def _draw(rng: np.random.Generator, start: tuple, push: tuple, window: tuple, horizon: float, ground: Ground,
          name: str, pushes: int = 1, directions: tuple = (0.0, 360.0)) -> Scenario:
    speed, direction = rng.uniform(*start), rng.uniform(*directions) % 360.0
    kicks = []
    for _ in range(pushes):
        size, angle, time = rng.uniform(*push), rng.uniform(0.0, 2 * np.pi), rng.uniform(*window)
        kicks.append(Push(time=round(float(time), 3), velocity=(float(size * np.cos(angle)), float(size * np.sin(angle)), 0.0)))
    return Scenario(start_speed=round(float(speed), 4), start_direction=round(float(direction), 2),
                    pushes=tuple(sorted(kicks, key=lambda p: p.time)), horizon=horizon, ground=ground, name=name)


def held_out(kind: str = "flat") -> tuple[Scenario, ...]:
    """The held-out set ``"flat"`` or ``"bumpy"`` (same pushes; bumps up to :data:`BUMPS` m)."""
    if kind not in SETS:
        raise ValueError(f"unknown held-out set {kind!r}; valid: {', '.join(SETS)}")
    scenarios = []
    for k in range(HELD_OUT_SIZE):
        ground = Ground() if kind == "flat" else Ground(bumps=BUMPS, seed=HELD_OUT_SEED)
        scenarios.append(_draw(np.random.default_rng([HELD_OUT_SEED, k]), START_SPEEDS, PUSH_SPEEDS, PUSH_TIMES,
                               HORIZON, ground, f"held-out-{kind}-{k:02d}"))
    return tuple(scenarios)


def training_scenarios(n: int, seed: int, horizon: float = HORIZON, start: tuple = START_SPEEDS,
                       push: tuple = PUSH_SPEEDS, window: tuple | None = None, pushes: int = 1,
                       bumps: float = 0.0, nominal: bool = True, directions: tuple = (0.0, 360.0)) -> list[dict]:
    """``n`` random scenarios like the held-out ones, from another seed, as dicts for an env's
    ``scenarios=``; ``nominal`` makes the first the env's own start with no push (the gait's
    home case). ``window`` is when pushes come (default: from 2 s to 5 s before the end);
    ``directions`` the range of start-push directions (degrees from the way the figure faces:
    (-30, 30) pushes him on roughly forward, for a curriculum); ``pushes=0`` none during the motion."""
    if seed == HELD_OUT_SEED:
        raise ValueError(f"seed {HELD_OUT_SEED} makes the held-out set; train on another")
    window = window or (min(2.0, horizon / 2), max(min(2.0, horizon / 2), horizon - 5.0))
    out = [Scenario(horizon=horizon, name="nominal").as_dict()] if nominal else []
    for k in range(n - len(out)):
        ground = Ground() if bumps == 0 else Ground(bumps=bumps, seed=seed)  # one world per ground: one pattern
        out.append(_draw(np.random.default_rng([seed, k]), start, push, window, horizon, ground,
                         f"train-{seed}-{k:02d}", pushes, directions).as_dict())
    return out


@dataclass
class ScenarioResult:
    """What one scenario's motion did, measured from the simulated state."""

    name: str
    survived: bool
    seconds: float  # until the fall, or the horizon
    forward: float  # m along the way the figure faced at the start
    sideways: float  # m across it (absolute)
    heading_change_deg: float
    alternating_forward_footfalls: int
    fitness: float
    com_xy: np.ndarray = field(repr=False)  # (m, 2) centre-of-mass path, for the plot
    com_times: np.ndarray = field(repr=False)  # (m,) s
    push_times: tuple[float, ...] = ()


@dataclass
class RobustnessReport:
    env_id: str
    set_name: str
    results: list[ScenarioResult]

    @property
    def survival_rate(self) -> float:
        return float(np.mean([r.survived for r in self.results]))

    def lines(self) -> list[str]:
        rows = [f"{'scenario':22s} {'survived':>8s} {'seconds':>7s} {'forward':>8s} {'sideways':>8s} {'heading':>8s} "
                f"{'footfalls':>9s}"]
        for r in self.results:
            rows.append(f"{r.name:22s} {'yes' if r.survived else 'FELL':>8s} {r.seconds:7.2f} {r.forward:8.2f} "
                        f"{r.sideways:8.2f} {r.heading_change_deg:8.1f} {r.alternating_forward_footfalls:9d}")
        fell = [r.seconds for r in self.results if not r.survived]
        rows.append(f"survived {sum(r.survived for r in self.results)} of {len(self.results)} "
                    f"({self.survival_rate:.0%}) on the held-out {self.set_name} set"
                    + (f"; falls at {np.min(fell):.1f}-{np.max(fell):.1f} s (median {np.median(fell):.1f})" if fell else "")
                    + f"; forward median {np.median([r.forward for r in self.results]):.2f} m")
        return rows


def robustness_report(env_id: str, x: np.ndarray, env_kwargs: dict | None = None, set_name: str = "flat",
                      scenarios: Sequence[Scenario] | None = None, footfalls: bool = True) -> RobustnessReport:
    """Play controller ``x`` on every scenario of a held-out set (or ``scenarios``) and measure it:
    a BSR controller on its one-step env, or a neural policy's weights on its policy-search env
    (``BSR/RexWalkPolicy-v0``: the scenario played through the twin it acts on). ``footfalls=False``
    leaves the footfalls uncounted (0), a quarter of the time, when only survival matters."""
    from bsr_gym.metrics import figure_of, foot_events, recording_poses

    scenarios = held_out(set_name) if scenarios is None else scenarios
    kwargs = {k: v for k, v in (env_kwargs or {}).items() if k not in ("scenarios", "aggregate", "n_steps", "horizon")}
    env = gym.make(env_id, scenarios=[scenarios[0]], **kwargs).unwrapped
    figure = recording_poses(env) if footfalls else figure_of(env)  # the env's own figure, or its twin's
    dt = figure.world.config.time_step
    results = []
    try:
        for scenario in scenarios:
            env.scenarios = (scenario,)
            fitness, info = env.evaluate(env.validate(x))
            body, trajectory = _played(env)
            terms = {k: float(v[0]) for k, v in info["scenarios"].items() if np.ndim(v) == 1}
            steps = foot_events(body, trajectory, figure.record_poses * dt)[1] if footfalls else 0
            results.append(_result(scenario, float(fitness), {**terms, "alternating_forward_footfalls": steps},
                                   trajectory, scenario.n_steps(env.n_steps, dt)))
    finally:
        env.close()
    return RobustnessReport(env_id, set_name, results)


def agent_robustness_report(folder, set_name: str = "flat", scenarios: Sequence[Scenario] | None = None) -> RobustnessReport:
    """A per-step agent's final policy (its run folder's ``policy.zip``) acting deterministically on
    every scenario of a held-out set (or ``scenarios``), through the run's twin, measured as a
    controller's motion is (:func:`bsr_gym.optimizers.agents.twin_episodes.policy_episode`)."""
    from bsr_gym.optimizers.agents.twin_episodes import policy_episode

    results = []
    for scenario in held_out(set_name) if scenarios is None else scenarios:
        episode = policy_episode(folder, scenario=scenario)
        results.append(_result(scenario, episode.episode_return, episode.metrics, episode.trajectory, episode.horizon))
    return RobustnessReport(episode.env_id, set_name, results)


def _result(scenario: Scenario, fitness: float, terms: dict, trajectory, horizon: int) -> ScenarioResult:
    """One scenario's measures: ``terms`` are the task's (``fell``, ``diverged``, ``forward``, ...) and
    the footfall count; it survived if it neither fell nor diverged before the ``horizon`` (steps)."""
    survived = not terms["fell"] and not terms["diverged"] and trajectory.steps == horizon
    return ScenarioResult(scenario.name, bool(survived), float(trajectory.times[-1]), terms.get("forward", np.nan),
                          terms.get("sideways", np.nan), terms.get("turn_deg", np.nan),
                          int(terms.get("alternating_forward_footfalls", 0)), float(fitness),
                          trajectory.com[:, :2].copy(), trajectory.times.copy(), tuple(p.time for p in scenario.pushes))


def _played(env) -> tuple:
    """(the body that moved, its trajectory) in the last play of ``env``: the body of the scenario's
    ground, a one-step env's own or the twin's a policy acts on."""
    twin = getattr(env, "twin", None)
    return (twin.stage.body if twin is not None else env._plays[-1][0].body), env.last_trajectory


def plot(report: RobustnessReport, path) -> Path:
    """Top view of every scenario's centre-of-mass path (green: survived, red: fell; a dot at each
    push) beside the time each scenario lasted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (top, bars) = plt.subplots(1, 2, figsize=(11, 4.5), gridspec_kw={"width_ratios": [1.2, 1]})
    for r in report.results:
        xy = r.com_xy - r.com_xy[0]
        top.plot(xy[:, 0], xy[:, 1], color="tab:green" if r.survived else "tab:red", lw=1, alpha=0.8)
        pushed = np.searchsorted(r.com_times, [t for t in r.push_times if t <= r.seconds])
        top.plot(xy[pushed, 0], xy[pushed, 1], "k.", ms=4)
    top.set(xlabel="x (m)", ylabel="y (m)", title="centre of mass, from each start", aspect="equal")
    names = [r.name.rsplit("-", 1)[-1] for r in report.results]
    bars.barh(names, [r.seconds for r in report.results],
              color=["tab:green" if r.survived else "tab:red" for r in report.results])
    for i, r in enumerate(report.results):
        for t in r.push_times:
            bars.plot(t, i, "k|", ms=8)
    bars.set(xlabel="seconds until a fall (or the end)", title=f"{report.survival_rate:.0%} survive ({report.set_name})")
    bars.invert_yaxis()
    figure.suptitle(f"{report.env_id}: held-out robustness test")
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return path


@dataclass
class SequenceResult:
    """One held-out scenario played through a sequence of controllers as one motion."""

    name: str
    survived: bool
    fell_in: int | None  # the segment it fell in
    seconds: float  # until the fall, or the end of the last segment


def sequence_report(segments: Sequence, scenarios: Sequence[Scenario] | None = None,
                    set_name: str = "flat") -> list[SequenceResult]:
    """Play controllers one after another as one motion (walk, turn, walk: each from the exact state
    the one before left the figure in) under each held-out scenario: its start push at the start,
    its pushes at their times in the whole motion. ``segments``: (env id, vector, env kwargs) each,
    e.g. :func:`bsr_gym.pretrained.load` results' fields; a prelude in the kwargs is ignored (the
    segments before are the prelude)."""
    import dataclasses

    scenarios = held_out(set_name) if scenarios is None else scenarios
    envs = [gym.make(env_id, **{k: v for k, v in kwargs.items() if k not in ("prelude", "scenarios", "horizon",
                                                                             "n_steps")}).unwrapped
            for env_id, _, kwargs in segments]
    dt = envs[0].world.config.time_step
    results = []
    try:
        for scenario in scenarios:
            state, elapsed, fell_in = None, 0.0, None
            for k, (env, (_, x, _)) in enumerate(zip(envs, segments)):
                duration = env.n_steps * dt
                pushes = tuple(dataclasses.replace(p, time=p.time - elapsed) for p in scenario.pushes
                               if elapsed <= p.time < elapsed + duration)
                part = dataclasses.replace(scenario, pushes=pushes, horizon=duration,
                                           start_speed=scenario.start_speed if k == 0 else None)
                env.start_state = env.body.rest if state is None else state
                trajectory = env.play(env.validate(x), part, stop_on_fall=True)
                if trajectory.fell or trajectory.diverged:
                    fell_in, elapsed = k, elapsed + float(trajectory.times[-1])
                    break
                state, elapsed = trajectory.final, elapsed + duration
            results.append(SequenceResult(scenario.name, fell_in is None, fell_in, elapsed))
    finally:
        for env in envs:
            env.close()
    return results
