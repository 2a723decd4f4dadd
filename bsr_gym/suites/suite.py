"""Benchmark suites as data: a versioned TOML file (``format = "bsr-bench/v1"``) naming the tasks
(env id and keywords), each task's budget in evaluations or in simulation steps, the seeds, and the
fitness targets of the fixed-target view.

A task of a suite file::

    [[tasks]]
    name = "rex-walk"                  # how the report names it
    env = "BSR/RexWalk-v0"
    env_kwargs = { backend = "mujoco" }
    budget = 1000                      # evaluations per run; or steps = 200_000, simulation steps
                                       # per run (a fall ends an evaluation early and costs less)
    targets = [-0.5, 0.0, 0.5, 1.0]    # fitness levels, increasing (the fixed-target view)
    held_out = "flat"                  # optional: each run's best is also played on this held-out
                                       # set of pushes and starts (bsr_gym.robustness), never searched on
    agent_env = "BSR/RexWalkControl-v0"  # optional: where SB3 agents (ppo, sac, td3) learn instead,
    agent_env_kwargs = {}                # acting at every control step of this per-step twin

A budget in simulation steps is the currency searches and per-step agents share: the
RL-against-evolution suite gives a search of policy weights (``BSR/RexWalkPolicy-v0``) and an
agent learning the same policy per step on the twin the same steps, and scores both by the same
motion fitness (a twin's episode return is its one-step env's fitness).

A suite file is read as data only (TOML, no code), and every field is checked: a missing field,
an unknown env or keyword, a budget below 1 or targets out of order is a ValueError naming the
file, the task and the field.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

FORMAT = "bsr-bench/v1"
SHIPPED = Path(__file__).parent / "data"
_MAX_SUITE_BYTES = 1 << 20


@dataclass(frozen=True)
class Task:
    """One task of a suite: an env with its keywords, a budget (of ``unit``), fitness targets."""

    name: str
    env: str
    env_kwargs: dict[str, Any]
    budget: int
    targets: tuple[float, ...]
    held_out: str | None = None  # a held-out set of bsr_gym.robustness ("flat", "bumpy") the best controller is scored on
    unit: str = "evaluations"  # or "steps": what budget counts
    agent_env: str | None = None  # the per-step twin SB3 agents learn on instead of env
    agent_env_kwargs: dict[str, Any] = field(default_factory=dict)

    def env_for(self, optimizer: str) -> tuple[str, dict[str, Any]]:
        """The env (and keywords) ``optimizer`` runs on: ``agent_env`` for an SB3 agent where the
        task names one, else ``env``."""
        if self.agent_env is not None:
            from bsr_gym.optimizers.agents.sb3 import sb3_agents

            if optimizer in sb3_agents():
                return self.agent_env, self.agent_env_kwargs
        return self.env, self.env_kwargs

    def budget_keywords(self) -> dict[str, int]:
        """``budget=`` or ``steps=`` for :func:`bsr_gym.optimizers.optimize`."""
        return {"budget" if self.unit == "evaluations" else "steps": self.budget}


@dataclass(frozen=True)
class Suite:
    """A named, versioned set of tasks run over the same seeds."""

    name: str
    version: int
    description: str
    seeds: tuple[int, ...]
    tasks: tuple[Task, ...]

    def task(self, name: str) -> Task:
        for task in self.tasks:
            if task.name == name:
                return task
        raise ValueError(f"suite {self.name!r} has no task {name!r}; it has {', '.join(t.name for t in self.tasks)}")

    @property
    def label(self) -> str:
        """``name@version``: what records and reports name the suite by."""
        return f"{self.name}@{self.version}"


def shipped() -> list[str]:
    """The names of the suites that ship with the package."""
    return sorted(path.stem for path in SHIPPED.glob("*.toml"))


def load_suite(name_or_path: str | Path) -> Suite:
    """A shipped suite by name (:func:`shipped`) or a suite file by path."""
    path = Path(name_or_path)
    if not path.suffix and str(name_or_path) in shipped():
        path = SHIPPED / f"{name_or_path}.toml"
    elif not path.is_file():
        raise ValueError(f"no suite {str(name_or_path)!r}: not a shipped suite ({', '.join(shipped())}) nor a .toml file")
    if path.stat().st_size > _MAX_SUITE_BYTES:
        raise ValueError(f"{path}: a suite file is at most {_MAX_SUITE_BYTES} bytes")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise ValueError(f"{path}: not a TOML suite file ({error})") from None
    return parse_suite(data, str(path))


def parse_suite(data: dict, where: str = "suite") -> Suite:
    """A :class:`Suite` from a suite file's parsed TOML; a ValueError names the first bad field."""
    if data.get("format") != FORMAT:
        raise ValueError(f"{where}: format must be {FORMAT!r}, got {data.get('format')!r}")
    name = _field(data, "name", str, where)
    version = _field(data, "version", int, where)
    seeds = _field(data, "seeds", list, where)
    if not seeds or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in seeds) or len(set(seeds)) < len(seeds):
        raise ValueError(f"{where}: seeds must be a non-empty list of distinct integers >= 0, got {seeds!r}")
    tasks = _field(data, "tasks", list, where)
    if not tasks:
        raise ValueError(f"{where}: a suite needs at least one [[tasks]] entry")
    parsed = tuple(_task(entry, f"{where}: tasks[{k}]") for k, entry in enumerate(tasks))
    names = [t.name for t in parsed]
    if len(set(names)) < len(names):
        raise ValueError(f"{where}: task names must be distinct, got {names}")
    return Suite(name, version, str(data.get("description", "")), tuple(seeds), parsed)


def _field(data: dict, key: str, kind: type, where: str) -> Any:
    if key not in data:
        raise ValueError(f"{where}: missing field {key!r}")
    value = data[key]
    if not isinstance(value, kind) or isinstance(value, bool):
        raise ValueError(f"{where}: {key} must be a {kind.__name__}, got {value!r}")
    return value


def _task(entry: Any, where: str) -> Task:
    import gymnasium as gym

    import bsr_gym  # noqa: F401  (registers the envs)
    from bsr_gym.inputs import env_keywords

    if not isinstance(entry, dict):
        raise ValueError(f"{where}: a task is a table of fields, got {entry!r}")
    known = {"name", "env", "env_kwargs", "budget", "steps", "targets", "held_out", "agent_env", "agent_env_kwargs"}
    if unknown := sorted(set(entry) - known):
        raise ValueError(f"{where}: unknown field {unknown[0]!r}; a task has {', '.join(sorted(known))}")
    name, env = _field(entry, "name", str, where), _field(entry, "env", str, where)
    where = f"{where} ({name})"
    if env not in gym.registry or not env.startswith("BSR/"):
        raise ValueError(f"{where}: unknown env {env!r}; `bsr-gym list` prints the env ids")
    kwargs = env_keywords(entry.get("env_kwargs", {}), env, where)
    made = _made(env, kwargs, "env_kwargs", where)
    agent_env, agent_kwargs = entry.get("agent_env"), {}
    if agent_env is not None:
        from bsr_gym.envs import is_twin

        if not isinstance(agent_env, str) or agent_env not in gym.registry or not is_twin(agent_env):
            raise ValueError(f"{where}: agent_env must be a per-step twin (BSR/RexWalkControl-v0; `bsr-gym list` "
                             f"prints them), got {agent_env!r}")
        agent_kwargs = env_keywords(entry.get("agent_env_kwargs", {}), agent_env, where)
        _made(agent_env, agent_kwargs, "agent_env_kwargs", where).close()
    elif "agent_env_kwargs" in entry:
        raise ValueError(f"{where}: agent_env_kwargs without agent_env")
    held_out = entry.get("held_out")
    if held_out is not None:
        from bsr_gym.metrics import figure_of
        from bsr_gym.robustness import SETS

        if held_out not in SETS:
            raise ValueError(f"{where}: held_out must be one of {', '.join(SETS)}, got {held_out!r}")
        if figure_of(made.unwrapped) is None:
            raise ValueError(f"{where}: held_out scores a figure with feet on pushes and starts; {env} is a lattice")
    made.close()
    if ("budget" in entry) == ("steps" in entry):
        raise ValueError(f"{where}: a task has one budget: budget (evaluations) or steps (simulation steps)")
    key, unit, one = ("budget", "evaluations", "evaluation") if "budget" in entry else ("steps", "steps", "simulation step")
    budget = _field(entry, key, int, where)
    if budget < 1:
        raise ValueError(f"{where}: {key} must be at least 1 {one}, got {budget}")
    targets = _field(entry, "targets", list, where)
    if (not targets or any(isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) for t in targets)
            or any(b <= a for a, b in zip(targets, targets[1:]))):
        raise ValueError(f"{where}: targets must be a non-empty list of finite fitnesses, increasing, got {targets!r}")
    return Task(name, env, kwargs, budget, tuple(float(t) for t in targets), held_out, unit, agent_env, agent_kwargs)


def _made(env: str, kwargs: dict, field_name: str, where: str):
    """``gym.make(env, **kwargs)``; an env that hands keywords on (a mass-spring spec's parameters)
    checks them when it is made."""
    import gymnasium as gym

    try:
        return gym.make(env, **kwargs)
    except (ValueError, TypeError) as error:
        raise ValueError(f"{where}: {env} cannot be made with {field_name} {kwargs}: {error}") from None
