"""The one-step env contract shared by every BSR env (docs/envs.md)."""
from __future__ import annotations

from abc import abstractmethod
from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from bsr_gym.controllers.genome import Genome
from bsr_gym.render import RENDER_FPS
from bsr_gym.scenarios import Scenario, as_scenarios, check_aggregate, combine, steps_of


class BSREnv(gym.Env):
    """A whole motion per step: the action is a controller, the reward its fitness.

    Subclasses set ``self.genome`` and implement :meth:`evaluate`. This class owns what every env
    shares: the spaces, input validation, and the one-step episode.
    """

    metadata = {"render_modes": ["rgb_array", "rgb_array_list"], "render_fps": RENDER_FPS}
    env_name = "BSR env"

    def __init__(self, genome: Genome, render_mode: str | None = None, scenarios: Sequence | None = None,
                 aggregate: str | float = "mean") -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.scenarios = None if scenarios is None else as_scenarios(scenarios)
        self.aggregate = check_aggregate(aggregate)
        self.render_mode = render_mode
        self._frames: list[np.ndarray] = []
        self.genome = genome
        self.action_space = gym.spaces.Box(-1.0, 1.0, (genome.size,), np.float32)
        # The observation carries nothing: a one-step episode is decided by the action alone.
        self.observation_space = gym.spaces.Box(0.0, 1.0, (1,), np.float32)
        self._observation = np.zeros(1, np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        return self._observation.copy(), {}

    def step(self, action):
        """Evaluate one controller; may be called again without ``reset`` (each step starts afresh)."""
        fitness, info = self.evaluate(self.validate(action))
        if self.render_mode is not None:
            self._frames = self.motion_frames()
        return self._observation.copy(), fitness, True, False, info

    def step_batch(self, actions) -> tuple[np.ndarray, list[dict[str, Any]]]:
        """Evaluate a batch of controllers, (C, D): (fitnesses (C,), infos). Each result is what
        :meth:`step` returns for that action alone; an env with a batched engine (the mass-spring
        envs with ``backend="numba"``) simulates the whole batch in one call. With a render mode,
        the frames are those of the last action's motion."""
        expected = f"a non-empty batch of actions, shape (C, {self.genome.size})"
        if not hasattr(actions, "__len__") or len(actions) == 0 or np.ndim(actions[0]) != 1:
            raise ValueError(f"{self._name()}: step_batch needs {expected}; got {type(actions).__name__} "
                             f"of shape {np.shape(actions) if hasattr(actions, '__len__') else ()}")
        vectors = np.stack([self.validate(a) for a in actions])
        results = self.evaluate_batch(vectors)
        if self.render_mode is not None:
            self._frames = self.motion_frames()
        return np.array([r[0] for r in results]), [r[1] for r in results]

    def evaluate_batch(self, vectors: np.ndarray) -> list[tuple[float, dict[str, Any]]]:
        """(fitness, info) of each controller of ``vectors`` (already valid); one at a time here."""
        return [self.evaluate(x) for x in vectors]

    def render(self):
        """``rgb_array``: the last frame of the last motion (the start pose before any step).
        ``rgb_array_list``: every frame of the last motion at ``metadata["render_fps"]``."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        frames = self._frames or [self.start_frame()]
        if self.render_mode == "rgb_array":
            return frames[-1]
        self._frames = []
        return frames

    @abstractmethod
    def motion_frames(self) -> list[np.ndarray]:
        """Frames of the last evaluated motion, uint8 (H, W, 3), at ``metadata["render_fps"]``."""

    @abstractmethod
    def start_frame(self) -> np.ndarray:
        """A frame of the starting state."""

    def validate(self, action: Any) -> np.ndarray:
        """The action as float64 in [-1, 1]^D, or a ValueError naming what is wrong."""
        return validate_vector(action, self.genome.size, self._name())

    def _name(self) -> str:
        return self.spec.id if self.spec is not None else self.env_name

    def score(self, trajectory: Any, **summary: Any) -> tuple[float, dict[str, Any]]:
        """The task's fitness of a simulated motion and the info dict: its terms, ``diverged`` and
        ``summary``. A diverged motion is not scored: it gets the task's ``diverged_fitness``."""
        self.last_trajectory = trajectory
        if trajectory.diverged:
            fitness, terms = self.task.diverged_fitness, {}
        else:
            fitness, terms = self.task.score(trajectory)
        return float(fitness), {**terms, "diverged": trajectory.diverged, **summary}

    def evaluate(self, vector: np.ndarray, timed: bool = False) -> tuple[float, dict[str, Any]]:
        """Simulate the controller ``vector`` (already valid) and return (fitness, info): one play,
        or one per scenario with their fitnesses combined by ``aggregate``."""
        if self.scenarios is None:
            return self._scored(vector, None, timed)
        return combine_plays(self.play_scenarios(vector, range(len(self.scenarios)), timed), self.aggregate)

    def play_scenarios(self, vector: np.ndarray, indices: Sequence[int], timed: bool = False) -> list[dict[str, Any]]:
        """The plays of controller ``vector`` (valid) under the scenarios ``indices`` of ``scenarios``:
        one dict each, ``fitness`` and the info of that play alone. A play does not depend on the
        plays before it, so the scenarios of one evaluation can be played by different workers and
        put together by :func:`combine_plays` (the evaluators of ``bsr_gym.optimizers`` do)."""
        plays = []
        for k in indices:
            fitness, info = self._scored(vector, self.scenarios[k], timed)
            # a diverged motion has no terms: NaN, so every scenario has every key
            plays.append({"fitness": fitness, **{name: np.nan for name in self.task.terms}, **info})
        return plays

    def _scored(self, vector: np.ndarray, scenario: Scenario | None, timed: bool) -> tuple[float, dict[str, Any]]:
        self.last_trajectory = self.play(vector, scenario, timed)
        return self.score(self.last_trajectory, **self.summary())

    @abstractmethod
    def play(self, vector: np.ndarray, scenario: Scenario | None, timed: bool = False) -> Any:
        """Simulate the controller ``vector`` once (under ``scenario``, or the env's own start) and
        return its trajectory."""

    def summary(self) -> dict[str, Any]:
        """What the info of the last play holds beside the task's terms (fixed shapes, so that
        infos stack in vector envs): at least ``steps``."""
        return {"steps": self.last_trajectory.steps}



def combine_plays(plays: list[dict[str, Any]], aggregate: str | float) -> tuple[float, dict[str, Any]]:
    """(fitness, info) of one evaluation from its plays, one per scenario in order
    (:meth:`BSREnv.play_scenarios`): the fitnesses combined by ``aggregate``, ``info["scenarios"]``
    every key of the plays stacked."""
    per_scenario = {key: _stacked([play[key] for play in plays]) for key in plays[0]}
    info = {"diverged": bool(per_scenario["diverged"].any()), "steps": int(per_scenario["steps"].sum()),
            "scenarios": per_scenario}
    return combine(per_scenario["fitness"], aggregate), info


def validate_vector(action: Any, size: int, name: str, low: Any = -1.0, high: Any = 1.0,
                    what: str = "action") -> np.ndarray:
    """``action`` as float64 in [low, high]^size (clipped), or a ValueError naming ``name``, ``what``
    it is and the problem."""
    def problem(text: str) -> ValueError:  # the message only when there is one: a twin validates every step
        bounds = "[-1, 1]" if np.all(np.equal(low, -1.0)) and np.all(np.equal(high, 1.0)) else "the action space's bounds"
        return ValueError(f"{name}: {what} must be a finite array of shape ({size},) in {bounds}; {text}")

    try:
        given = np.asarray(action)
    except (TypeError, ValueError) as error:
        raise problem(f"cannot read it as an array ({error})") from None
    if given.dtype.kind not in "iuf":  # a bool, complex, string or object array is no action (numpy would cast it)
        raise problem(f"cannot convert it to floats: it is an array of {given.dtype}")
    vector = given.astype(np.float64, copy=False)
    if vector.shape != (size,):
        raise problem(f"got shape {vector.shape}")
    if not np.isfinite(vector).all():
        bad = np.flatnonzero(~np.isfinite(vector))
        shown = ", ".join(f"[{i}]={vector[i]}" for i in bad[:8]) + (" ..." if bad.size > 8 else "")
        raise problem(f"{bad.size} non-finite entries: {shown}")
    return np.clip(vector, low, high)


def _stacked(values: list) -> np.ndarray:
    """Per-scenario values as one array along a first axis; arrays of different lengths (other
    horizons) are padded to the longest by repeating their last row."""
    arrays = [np.asarray(v) for v in values]
    longest = max((len(a) for a in arrays if a.ndim), default=0)
    return np.stack([padded(a, longest) if a.ndim else a for a in arrays])


def padded(rows: np.ndarray, length: int) -> np.ndarray:
    """``rows`` cut to ``length`` rows or padded by repeating the last one: info arrays keep one
    shape whatever the motion did (a fall ends it early), so vector envs can stack them. The
    rows after the motion ended hold where it ended; ``steps`` in the info says when that was."""
    rows = np.asarray(rows)
    if len(rows) >= length:
        return rows[:length]
    return np.concatenate([rows, np.repeat(rows[-1:], length - len(rows), axis=0)])


def episode_steps(n_steps: int | None, horizon: float | None, dt: float, default: int) -> int:
    """The episode's physics steps from ``n_steps`` or ``horizon`` (s), not both; ``default`` if neither."""
    if n_steps is not None and horizon is not None:
        raise ValueError(f"give n_steps or horizon (s), not both; got n_steps={n_steps}, horizon={horizon}")
    if horizon is not None:
        if not (isinstance(horizon, (int, float)) and np.isfinite(horizon) and horizon > 0):
            raise ValueError(f"horizon must be a duration > 0 (s), got {horizon!r}")
        return steps_of(horizon, dt)
    steps = default if n_steps is None else n_steps
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"n_steps must be a positive integer, got {n_steps!r}")
    return int(steps)
