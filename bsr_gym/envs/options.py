"""An articulated env's keywords in five typed groups: the controller the action encodes, what one
step plays, how it is scored, which engine simulates it and what is kept to be seen.

``gym.make`` takes the keywords flat, as Gymnasium's envs do, and the groups spell the same
keywords: ``gym.make(env_id, **EpisodeOptions(horizon=20.0).keywords())`` is
``gym.make(env_id, horizon=20.0)``. Each group checks its own fields when it is made, so a wrong
value is refused with its keyword's name whichever way it came, and the env keeps what it was made
with as ``env.unwrapped.options``. The groups' defaults are the env's defaults (one place).
"""
from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass, field
from typing import Any, ClassVar, Sequence

from bsr_gym.envs.base import BSREnv, episode_steps
from bsr_gym.scenarios import Scenario, as_scenarios, check_aggregate
from bsr_gym.sim.world import PhysicsConfig


def _positive(value: Any, integer: bool) -> bool:
    kind = numbers.Integral if integer else numbers.Real
    return isinstance(value, kind) and not isinstance(value, bool) and 0 < value < float("inf")


class _Group:
    """What every group shares: its fields as flat env keywords."""

    def keywords(self) -> dict[str, Any]:
        """The group as the env keywords it stands for."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class ControllerOptions(_Group):
    """The BSR controller the action encodes: its kind (``"time"``, ``"time-symmetric"``,
    ``"sensor"``, ``"sensor-affine"``), its rules (None: 4 time-based, 2 symmetric, 10 sensor) and the time-based
    script's period ``t_per`` in seconds (None: a fifth of the paper's episode)."""

    controller: str = "time"
    n_rules: int | None = None
    t_per: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.controller, str):
            raise ValueError(f"controller must be the name of a controller kind, got {self.controller!r}")
        if self.n_rules is not None and not _positive(self.n_rules, integer=True):
            raise ValueError(f"n_rules must be a positive integer or None (the kind's default), got {self.n_rules!r}")
        if self.t_per is not None and not _positive(self.t_per, integer=False):
            raise ValueError(f"t_per must be a period > 0 (s) or None (a fifth of the paper's episode), got {self.t_per!r}")


@dataclass(frozen=True)
class EpisodeOptions(_Group):
    """What one step plays: ``n_steps`` physics steps or ``horizon`` seconds (not both; neither:
    the paper's 1000 steps), from where the ``prelude`` controllers left the figure, on each of
    the ``scenarios`` (pushes, starts, grounds, horizons; dicts become :class:`Scenario`)."""

    n_steps: int | None = None
    horizon: float | None = None
    prelude: Sequence[Any] = ()
    scenarios: Sequence[Scenario | dict] | None = None

    def __post_init__(self) -> None:
        self.steps(1.0, 1)  # checks n_steps and horizon (the time step only scales them)
        if isinstance(self.prelude, (str, bytes)) or not isinstance(self.prelude, Sequence):
            raise ValueError(f"prelude must be a list of controller vectors, got {self.prelude!r}")
        if self.scenarios is not None:
            object.__setattr__(self, "scenarios", as_scenarios(self.scenarios))

    def steps(self, time_step: float, default: int) -> int:
        """The episode's physics steps at ``time_step`` (``default`` if neither length is given)."""
        return episode_steps(self.n_steps, self.horizon, time_step, default)


@dataclass(frozen=True)
class ScoringOptions(_Group):
    """How a motion is scored: ``task_options`` override the task's weights (e.g.
    ``{"step_bonus": 0.0}`` for Bob), and ``aggregate`` combines the scenarios' fitnesses
    (``"mean"``, ``"min"``, ``"median"`` or a quantile in [0, 1])."""

    task_options: dict[str, Any] | None = None
    aggregate: str | float = "mean"

    def __post_init__(self) -> None:
        if self.task_options is not None and not isinstance(self.task_options, dict):
            raise ValueError(f"task_options must be a dict of the task's weights or None, got {self.task_options!r}")
        object.__setattr__(self, "aggregate", check_aggregate(self.aggregate))


@dataclass(frozen=True)
class EngineOptions(_Group):
    """Which engine simulates (``backend``: None picks PyBullet where it is installed, else
    MuJoCo), on how many of MuJoCo's rollout ``threads`` a batch runs, and the ``physics``."""

    backend: str | None = None
    threads: int = 1
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)

    def __post_init__(self) -> None:
        if self.backend is not None and not isinstance(self.backend, str):
            raise ValueError(f"backend must be an engine's name or None, got {self.backend!r}")
        if not _positive(self.threads, integer=True):
            raise ValueError(f"threads must be a positive integer (MuJoCo's rollout threads), got {self.threads!r}")
        if not isinstance(self.physics, PhysicsConfig):
            raise ValueError(f"physics must be a PhysicsConfig, got {self.physics!r}")


@dataclass(frozen=True)
class OutputOptions(_Group):
    """What is kept to be seen: frames (``render_mode``), PyBullet's window (``gui``), the sensor
    controller's senses (``record_senses``) and a pose every ``record_poses`` physics steps (0: none)."""

    render_mode: str | None = None
    gui: bool = False
    record_senses: bool = False
    record_poses: int = 0

    def __post_init__(self) -> None:
        modes = BSREnv.metadata["render_modes"]
        if self.render_mode is not None and self.render_mode not in modes:
            raise ValueError(f"render_mode must be one of {modes} or None, got {self.render_mode!r}")
        for name in ("gui", "record_senses"):
            value = getattr(self, name)
            if isinstance(value, str) or value not in (True, False):  # numpy's bools and 0/1 too
                raise ValueError(f"{name} must be True or False, got {value!r}")
            object.__setattr__(self, name, bool(value))
        if self.record_poses != 0 and not _positive(self.record_poses, integer=True):
            raise ValueError(f"record_poses must be 0 or a positive number of physics steps, got {self.record_poses!r}")


@dataclass(frozen=True)
class ArticulatedOptions:
    """Every keyword of :class:`bsr_gym.envs.articulated.ArticulatedEnv` but its character and
    task, in its group. ``ArticulatedOptions.of(horizon=20.0)`` routes flat keywords to their
    groups; :meth:`keywords` gives them back flat."""

    controller: ControllerOptions = field(default_factory=ControllerOptions)
    episode: EpisodeOptions = field(default_factory=EpisodeOptions)
    scoring: ScoringOptions = field(default_factory=ScoringOptions)
    engine: EngineOptions = field(default_factory=EngineOptions)
    output: OutputOptions = field(default_factory=OutputOptions)

    GROUPS: ClassVar[dict[str, type]] = {"controller": ControllerOptions, "episode": EpisodeOptions,
                                         "scoring": ScoringOptions, "engine": EngineOptions, "output": OutputOptions}

    @classmethod
    def of(cls, **keywords: Any) -> ArticulatedOptions:
        """The groups of these flat keywords (the others at their defaults); an unknown keyword is
        a TypeError naming the valid ones."""
        owner = {f.name: group for group, kind in cls.GROUPS.items() for f in dataclasses.fields(kind)}
        if unknown := sorted(set(keywords) - set(owner)):
            raise TypeError(f"unknown env keyword {unknown[0]!r}; valid: {', '.join(owner)}")
        split: dict[str, dict[str, Any]] = {group: {} for group in cls.GROUPS}
        for name, value in keywords.items():
            split[owner[name]][name] = value
        return cls(**{group: kind(**split[group]) for group, kind in cls.GROUPS.items()})

    def keywords(self) -> dict[str, Any]:
        """Every keyword, flat, as ``gym.make`` takes them."""
        return {name: value for group in self.GROUPS for name, value in getattr(self, group).keywords().items()}
