"""What bsr-gym reads from files, checked where it comes in.

Controller files, run configurations, study records, character files and studio requests all
come from somewhere else: each reader here turns bytes into data or raises one ValueError that
names the file, the field and the form expected. Nothing is executed: JSON and ``.npy``/``.npz``
with pickles refused are the only formats read.
"""
from __future__ import annotations

import inspect
import json
from pathlib import Path
from typing import Any

import numpy as np

MAX_JSON_BYTES = 100_000_000  # a controller, record or run file larger than this is refused unread
MAX_DEPTH = 64  # JSON nested deeper than this is no file bsr-gym writes
# env keywords a file may not set: how a motion is shown is the command's choice, not the file's
# (gui=True opens a window, and in the studio would take the server down with it)
NOT_FROM_FILES = ("gui", "render_mode")


def parse_json(text: str | bytes, where: str, max_bytes: int = MAX_JSON_BYTES) -> Any:
    """JSON text (UTF-8 bytes or a string) as data; a ValueError naming ``where`` for anything else:
    too large, not UTF-8, not JSON, or nested deeper than :data:`MAX_DEPTH`."""
    if len(text) > max_bytes:
        raise ValueError(f"{where}: {len(text):,} bytes, more than the {max_bytes:,} a file may hold")
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as error:
            raise ValueError(f"{where}: not UTF-8 text (byte {error.start})") from None
    if _depth(text) > MAX_DEPTH:
        raise ValueError(f"{where}: JSON nested more than {MAX_DEPTH} deep")
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{where}: not JSON ({error.msg} at line {error.lineno}, column {error.colno})") from None
    except RecursionError:  # the depth count above skips strings; belt and braces
        raise ValueError(f"{where}: JSON nested too deep") from None


def _depth(text: str) -> int:
    """The deepest nesting of brackets outside strings (before parsing: the parser recurses)."""
    depth = deepest = 0
    in_string = escaped = False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def read_json(path: str | Path, what: str, max_bytes: int = MAX_JSON_BYTES) -> Any:
    """The JSON file at ``path`` (a ``what``: "controller file", "character file") as data."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise ValueError(f"{path}: {size:,} bytes, more than the {max_bytes:,} a {what} may hold")
        raw = path.read_bytes()
    except OSError as error:
        raise ValueError(f"{path}: cannot read the {what} ({error.strerror or error})") from None
    return parse_json(raw, str(path), max_bytes)


def read_npy(path: str | Path) -> np.ndarray:
    """One array from an ``.npy`` file, pickles refused; an ``.npz`` is refused naming what it is."""
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as error:
        raise ValueError(f"{path}: not a readable .npy array ({error})") from None
    if not isinstance(data, np.ndarray):  # np.load opens an .npz whatever the file is called
        data.close()
        raise ValueError(f"{path}: an .npz archive of several arrays, not one .npy vector")
    return data


def real_vector(data: Any, where: str) -> np.ndarray:
    """``data`` as a 1-D float64 vector of finite real numbers (a list of numbers, or an array of
    integers or floats); booleans, complex numbers, strings, nested lists are refused."""
    if isinstance(data, np.ndarray):
        array = data
    else:
        if not isinstance(data, list) or not all(type(v) in (int, float) for v in data):
            raise ValueError(f"{where}: a controller vector is a list of numbers, got "
                             f"{json.dumps(data, default=repr)[:60]}")
        array = np.asarray(data, dtype=float)
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{where}: a controller vector holds real numbers, got an array of {array.dtype}")
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"{where}: a controller vector is one row of numbers, got an array of shape {array.shape}")
    array = array.astype(float)
    if not np.isfinite(array).all():
        raise ValueError(f"{where}: a controller vector is finite; entry {int(np.flatnonzero(~np.isfinite(array))[0])} "
                         f"is {array[~np.isfinite(array)][0]}")
    return array


def registered_env(env_id: Any, where: str) -> str:
    """``env_id`` if it is one of bsr-gym's registered envs, else a ValueError listing them."""
    import gymnasium as gym

    import bsr_gym  # noqa: F401  (registers the ids)

    if not isinstance(env_id, str) or not env_id.startswith("BSR/") or env_id not in gym.registry:
        known = sorted(name for name in gym.registry if name.startswith("BSR/"))
        raise ValueError(f"{where}: {env_id!r} is not a bsr-gym env; the envs are {', '.join(known)}")
    return env_id


def env_keywords(kwargs: Any, env_id: str, where: str) -> dict:
    """Env keywords from a file: an object of the keywords ``env_id`` takes, none of
    :data:`NOT_FROM_FILES`; a ValueError naming the first that is not."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    if kwargs is None:
        return {}
    if not isinstance(kwargs, dict):
        raise ValueError(f"{where}: env_kwargs must be an object of env keywords, got {type(kwargs).__name__}")
    parameters = inspect.signature(load_env_creator(gym.spec(env_id).entry_point)).parameters
    # an env that hands keywords on (a twin to its one-step env) checks them itself, when it is made
    forwards = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values())
    for key in kwargs:
        if not isinstance(key, str) or key in NOT_FROM_FILES:
            raise ValueError(f"{where}: env keyword {key!r} cannot come from a file (the command chooses how a "
                             "motion is shown)")
        if key not in parameters and not forwards:
            raise ValueError(f"{where}: {env_id} takes no env keyword {key!r}; it takes "
                             f"{', '.join(k for k in parameters if k not in ('self', *NOT_FROM_FILES))}")
    return dict(kwargs)
