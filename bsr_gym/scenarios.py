"""Scenarios: the conditions one evaluation is played under, and how their fitnesses combine.

An env made with ``scenarios=[...]`` plays every controller once per scenario and returns one
fitness, the ``aggregate`` of the scenarios' fitnesses. A scenario says

- how the motion starts: ``start_speed`` (m/s) in ``start_direction`` (degrees counter-clockwise
  from the way the figure faces), replacing the character's own start velocity (Bob's 0.2 m/s
  forward); ``None`` keeps the character's own;
- what happens during it: ``pushes``, each a sudden change of the whole figure's velocity (m/s,
  world frame) or a force on the root (N) held for a duration, at a time (s after the start);
- how long it lasts: ``horizon`` (s; ``None`` keeps the env's ``n_steps``);
- what it stands on: ``ground``, flat or bumpy (:class:`Ground`).

Everything is plain data with a JSON form (``as_dict`` / :func:`as_scenario`), so scenario sets
travel to worker processes and into a run folder's ``config.json`` and come back the same.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np


@dataclass(frozen=True)
class Push:
    """A disturbance at ``time`` s: ``velocity`` (m/s) added to the whole figure at once, and/or
    ``force`` (N, world frame) on the root's centre of mass for ``duration`` s."""

    time: float
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    duration: float = 0.0

    def __post_init__(self) -> None:
        _vector(self, "velocity"), _vector(self, "force")
        if not (np.isfinite(self.time) and self.time >= 0 and np.isfinite(self.duration) and self.duration >= 0):
            raise ValueError(f"a push needs time >= 0 and duration >= 0 (s), got time={self.time}, duration={self.duration}")
        if any(self.force) and self.duration <= 0:
            raise ValueError(f"a push with a force needs a duration > 0 (s), got {self.duration}")


@dataclass(frozen=True)
class Ground:
    """Flat (``bumps=0``), or the plane strewn with bumps up to ``bumps`` m high.

    A bump is a flat-topped block ``bump_width`` m square, of a height uniform in
    [bumps / 2, bumps]; a ``coverage`` share of the cells of a grid ``size`` m wide, centred on
    the start, hold one (drawn from ``seed``). Within ``flat_radius`` m of the start there is
    none, so every figure starts as it does on the plane. Blocks, not a heightfield: PyBullet's
    heightfield is a triangle mesh whose edges kick point feet (measured: Rex's walk falls at 6.5 s
    on a heightfield 1e-9 m high that should be the plane), while a block's top is a plane.
    """

    bumps: float = 0.0
    seed: int = 0
    bump_width: float = 0.25
    coverage: float = 0.35
    flat_radius: float = 0.6
    size: float = 64.0

    def __post_init__(self) -> None:
        if not (0 <= self.bumps < 1 and self.bump_width > 0 and 0 < self.coverage <= 1 and self.flat_radius >= 0
                and self.size > 2 * self.flat_radius):
            raise ValueError(f"a ground needs 0 <= bumps < 1 m, bump_width > 0, 0 < coverage <= 1, "
                             f"size > 2 x flat_radius; got {self}")

    @property
    def flat(self) -> bool:
        return self.bumps == 0.0

    def heights(self) -> np.ndarray:
        """(n, n) height (m) of the block in each grid cell (0: none), row = y, column = x."""
        n = int(np.ceil(self.size / self.bump_width))
        rng = np.random.default_rng(self.seed)
        heights = np.round(rng.uniform(self.bumps / 2, self.bumps, (n, n)), 5) * (rng.random((n, n)) < self.coverage)
        centres = self.cell_centres(n)
        heights[np.hypot(*np.meshgrid(centres, centres)) < self.flat_radius + self.bump_width] = 0.0
        return heights

    def cell_centres(self, n: int) -> np.ndarray:
        return (np.arange(n) - (n - 1) / 2) * self.bump_width

    def blocks(self) -> tuple[np.ndarray, np.ndarray]:
        """(centres (k, 3), half extents (k, 3)) of the bumps' blocks, standing on z = 0."""
        heights = self.heights()
        rows, cols = np.nonzero(heights)
        centres = self.cell_centres(len(heights))
        h = heights[rows, cols]
        half = np.column_stack([np.full_like(h, self.bump_width / 2), np.full_like(h, self.bump_width / 2), h / 2])
        return np.column_stack([centres[cols], centres[rows], h / 2]), half

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Ground height (m) under points ``xy`` (..., 2): the top of the block there, or 0."""
        xy = np.asarray(xy, float)
        if self.flat:
            return np.zeros(xy.shape[:-1])
        heights = self._table()
        n = len(heights)
        index = np.floor(xy / self.bump_width + n / 2).astype(int)
        inside = ((index >= 0) & (index < n)).all(axis=-1)
        index = np.clip(index, 0, n - 1)
        return np.where(inside, heights[index[..., 1], index[..., 0]], 0.0)

    def _table(self) -> np.ndarray:
        cached = _HEIGHTS.get(self)
        if cached is None:
            cached = _HEIGHTS[self] = self.heights()
        return cached


_HEIGHTS: dict[Ground, np.ndarray] = {}


@dataclass(frozen=True)
class Scenario:
    """The conditions of one play of a controller (see the module docstring)."""

    start_speed: float | None = None
    start_direction: float = 0.0
    pushes: tuple[Push, ...] = ()
    horizon: float | None = None
    ground: Ground = field(default_factory=Ground)
    name: str = ""

    def __post_init__(self) -> None:
        if self.start_speed is not None and not (np.isfinite(self.start_speed) and self.start_speed >= 0):
            raise ValueError(f"start_speed must be a speed >= 0 (m/s) or None, got {self.start_speed}")
        if self.horizon is not None and not (np.isfinite(self.horizon) and self.horizon > 0):
            raise ValueError(f"horizon must be a duration > 0 (s) or None, got {self.horizon}")
        if not np.isfinite(self.start_direction):
            raise ValueError(f"start_direction must be finite (degrees), got {self.start_direction}")

    def start_velocity(self, yaw: float) -> np.ndarray | None:
        """The start push in the world frame for a figure facing ``yaw`` (rad), or None."""
        if self.start_speed is None:
            return None
        angle = yaw + math.radians(self.start_direction)
        return np.array([math.cos(angle), math.sin(angle), 0.0]) * self.start_speed

    def n_steps(self, default: int, dt: float) -> int:
        return default if self.horizon is None else steps_of(self.horizon, dt)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def steps_of(horizon: float, dt: float) -> int:
    """Physics steps of ``dt`` s in a horizon of ``horizon`` s (at least one)."""
    return max(1, int(round(horizon / dt)))


def _vector(push: Push, name: str) -> None:
    value = tuple(float(v) for v in getattr(push, name))
    if len(value) != 3 or not np.all(np.isfinite(value)):
        raise ValueError(f"a push's {name} must be 3 finite numbers (x, y, z), got {getattr(push, name)!r}")
    object.__setattr__(push, name, value)


def _from_dict(cls, data: Any, where: str):
    """``cls(**data)`` with nested dataclasses, naming an unknown or bad field and where it is."""
    if isinstance(data, cls):
        return data
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a {cls.__name__} or a dict of its fields, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ValueError(f"{where}: unknown {cls.__name__} fields {unknown}; valid: {sorted(fields)}")
    values = dict(data)
    if cls is Scenario:
        if "pushes" in values:
            values["pushes"] = tuple(_from_dict(Push, p, f"{where}.pushes[{k}]") for k, p in enumerate(values["pushes"]))
        if "ground" in values:
            values["ground"] = _from_dict(Ground, values["ground"], f"{where}.ground")
    try:
        return cls(**values)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{where}: {error}") from None


def as_scenario(data: Scenario | dict, where: str = "scenario") -> Scenario:
    """A :class:`Scenario` from itself or from its dict form (``as_dict``); a ValueError names a bad field."""
    return _from_dict(Scenario, data, where)


def as_scenarios(data: Sequence[Scenario | dict]) -> tuple[Scenario, ...]:
    if isinstance(data, (str, bytes, dict)) or not isinstance(data, Sequence) or len(data) == 0:
        raise ValueError(f"scenarios must be a non-empty list of Scenario objects or dicts, got {data!r}")
    return tuple(as_scenario(s, f"scenarios[{k}]") for k, s in enumerate(data))


AGGREGATES = ("mean", "min", "median")


def check_aggregate(aggregate: str | float) -> str | float:
    """``"mean"``, ``"min"``, ``"median"`` or a quantile q in [0, 1] (0.25: the fitness that a
    quarter of the scenarios fall below)."""
    if isinstance(aggregate, str) and aggregate in AGGREGATES:
        return aggregate
    if isinstance(aggregate, (int, float)) and not isinstance(aggregate, bool) and 0.0 <= aggregate <= 1.0:
        return float(aggregate)
    raise ValueError(f"aggregate must be one of {', '.join(AGGREGATES)} or a quantile in [0, 1], got {aggregate!r}")


def combine(fitnesses: np.ndarray, aggregate: str | float) -> float:
    """One fitness from the scenarios' fitnesses."""
    if aggregate == "mean":
        return float(np.mean(fitnesses))
    if aggregate == "min":
        return float(np.min(fitnesses))
    if aggregate == "median":
        return float(np.median(fitnesses))
    return float(np.quantile(fitnesses, aggregate))
