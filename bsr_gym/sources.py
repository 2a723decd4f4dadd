"""Where a controller comes from: a shipped controller's name, a run folder (its best) or a
.json/.npy vector file, as the command line names them (``replay``, ``compose``, ``train --x0``,
``seed --from``)."""
from __future__ import annotations

import inspect
import json
import reprlib
from pathlib import Path
from typing import Sequence

import gymnasium as gym
import numpy as np

from bsr_gym.inputs import env_keywords, read_json, read_npy, real_vector, registered_env


# env keywords that change how a controller is evaluated, not what its vector encodes: a
# controller found on a 4 s episode plays on a 20 s one, or under scenarios, as the same controller
EVALUATION_ONLY = ("n_steps", "horizon", "scenarios", "aggregate", "task_options", "record_senses", "record_poses",
                   "render_mode", "gui")


def agent_run(source: str) -> Path | None:
    """The run folder ``source`` names when a per-step agent learned in it (its best is an episode,
    not a controller vector), else None."""
    from bsr_gym import optimizers

    path = Path(source)
    if not (path / "config.json").is_file():
        return None
    try:
        return path if optimizers.RunFolder(path).best().get("x", ()) is None else None
    except (OSError, ValueError):  # a broken folder: controller_source says what is wrong with it
        return None


def controller_source(source: str, env_id: str | None) -> tuple[str, np.ndarray, dict]:
    """(env id, vector, env kwargs) from a shipped controller's name, a run folder, a .json/.npy
    vector and --env, or a .json file that names its env: ``{"env_id", "env_kwargs", "x"}``, alone or
    as its ``"controller"`` (a record of studies/rl_vs_evolution/rl_study.py)."""
    from bsr_gym import optimizers
    from bsr_gym import pretrained

    path = Path(source)
    if not path.exists() and (source in pretrained.names() or source in gym.registry):
        shipped = pretrained.load(source) if source in pretrained.names() else pretrained.for_env(source)
        return shipped.env_id, shipped.x, shipped.env_kwargs
    if path.is_dir():
        folder = optimizers.RunFolder(path)
        config = folder.config
        env_id = registered_env(config.get("env_id"), f"{path / 'config.json'}: field 'env_id'")
        env_kwargs = env_keywords(config.get("env_kwargs"), env_id, f"{path / 'config.json'}")
        best = folder.best()
        if not isinstance(best, dict) or "x" not in best:
            raise ValueError(f"{path / 'best.json'} holds no controller: expected an object with \"x\"")
        if best["x"] is None:
            raise ValueError(f"{source} was learned by a per-step agent ({config.get('optimizer')}): its controller is "
                             f"{path / 'policy.zip'}, a policy for {env_id}, not a controller vector")
        return env_id, real_vector(best["x"], f"{path / 'best.json'}: field 'x'"), env_kwargs
    if not path.is_file():
        raise ValueError(f"{source} is neither a shipped controller ({', '.join(pretrained.names())}) or an env id "
                         "(its shipped controller), a run folder nor a controller file (.json or .npy)")
    data = read_npy(path) if path.suffix == ".npy" else read_json(path, "controller file")
    if isinstance(data, dict):
        data = data.get("controller", data)
        if isinstance(data, dict) and "history" in data and "x" not in data:  # a study record without one
            raise ValueError(f"{source} is a study record that holds no controller: an agent's policy stays in its "
                             "run folder, and records written before records held controllers have none")
        if not isinstance(data, dict) or "x" not in data:
            raise ValueError(f"{source} holds no controller: expected a list of numbers or a dict with \"x\"")
    named = data.get("env_id") if isinstance(data, dict) else None
    if env_id is None and named is None:
        raise ValueError("a controller file needs --env ENV")
    if named is not None:
        named = registered_env(named, f"{source}: field 'env_id'")
    if named is not None and env_id not in (None, named):
        raise ValueError(f"{source} is a controller for {named}, not for --env {env_id}")
    x = real_vector(data["x"] if isinstance(data, dict) else data, f"{source}" + (": field 'x'" if isinstance(data, dict) else ""))
    if named is None:
        return env_id, x, {}
    return named, x, env_keywords(data.get("env_kwargs"), named, str(source))


def start_vector(source: str, env_id: str, env_kwargs: dict) -> np.ndarray:
    """The controller a search starts from: a shipped controller's name, a run folder or a vector file.

    A shipped controller or a run must come from the same env and env keywords: the same vector
    means another controller on another env (or another prelude).
    """
    from gymnasium.envs.registration import load_env_creator

    from bsr_gym import pretrained
    from bsr_gym.optimizers.run_folder import jsonable

    if source in pretrained.names():
        shipped = pretrained.load(source)
        found_on, vector, found_with = shipped.env_id, shipped.x, shipped.env_kwargs
    elif Path(source).exists():
        found_on, vector, found_with = controller_source(source, env_id)
        found_with = found_with if Path(source).is_dir() else env_kwargs
    else:
        raise ValueError(f"{source} is neither a shipped controller ({', '.join(pretrained.names())}), "
                         "a run folder nor a .json/.npy vector file")
    if found_on != env_id:
        raise ValueError(f"{source} was found on {found_on}, not {env_id}")
    # {} and {"controller": <its default>} make the same env: compare what each keyword comes to
    spec = gym.spec(env_id)
    parameters = inspect.signature(load_env_creator(spec.entry_point)).parameters
    defaults = {**{k: v.default for k, v in parameters.items()}, **spec.kwargs}
    named = {*found_with, *env_kwargs}

    def effective(kwargs: dict) -> dict:
        return json.loads(json.dumps({k: kwargs.get(k, defaults.get(k)) for k in named}, default=jsonable))

    found, asked = effective(found_with), effective(env_kwargs)
    for key in EVALUATION_ONLY:  # how a controller is judged, not what its vector means
        found.pop(key, None), asked.pop(key, None)
    if different := [k for k in sorted(named) if found.get(k) != asked.get(k)]:
        def keys(kw: dict) -> str:
            return ", ".join(f"{k}={reprlib.repr(kw.get(k))}" for k in different)
        raise ValueError(f"{source} was found with {keys(found)}; this run has {keys(asked)} "
                         "(pass the same with --env-kwarg)")
    return vector


def pretrained_segments(source: str) -> list:
    """The shipped controllers that ``source`` names: an env id, a controller name or a sequence."""
    from bsr_gym import pretrained

    if source in pretrained.SEQUENCES:
        return [pretrained.load(name) for name in pretrained.SEQUENCES[source]]
    if source in pretrained.names():
        return [pretrained.load(source)]
    if source in gym.registry:
        return [pretrained.for_env(source)]
    raise ValueError(f"{source!r} is neither an env id nor a shipped controller; shipped: "
                     f"{', '.join(pretrained.names() + list(pretrained.SEQUENCES))}")


def check_composable(labels: Sequence[str], sources: Sequence[tuple[str, np.ndarray, dict]]) -> None:
    """A ValueError unless ``sources`` ((env id, vector, env kwargs), named by ``labels``) can play
    one after another, each from where the one before left the figure (``bsr-gym compose``'s
    preludes): articulated figures only, one figure and one controller kind throughout."""
    from bsr_gym.envs import is_articulated

    figures = []
    for label, (env_id, _, env_kwargs) in zip(labels, sources):
        if not is_articulated(env_id):
            raise ValueError(f"{label} ({env_id}): compose plays articulated figures one after another; "
                             "mass-spring envs and neural policies take no prelude")
        made = {**gym.spec(env_id).kwargs, **env_kwargs}
        figures.append((made["character"], made.get("controller", "time"),
                        {k: v for k, v in env_kwargs.items() if k not in (*EVALUATION_ONLY, "prelude", "controller")}))
    if len({repr(f) for f in figures}) > 1:
        listed = "; ".join(f"{label}: {c} with the {k} controller" + "".join(f", {a}={v!r}" for a, v in rest.items())
                           for label, (c, k, rest) in zip(labels, figures))
        raise ValueError(f"compose needs one figure, one controller kind and the same settings (the engine, the "
                         f"ground) throughout, got {listed}")
