"""The folder a run writes: configuration, per-evaluation history, best controller, checkpoint.

    run/
      config.json      what was run (env, optimizer, seed, budget, hyperparameters, env kwargs)
      history.csv      one row per evaluation: index, fitness, best, elapsed, steps, cpu  (appended as it goes)
      best.json        the best controller so far: fitness, vector, decoded controller, info
      checkpoint.npz   optimizer and driver state every N evaluations, for --resume: data only (numbers,
                       arrays, random generators' states; never a pickle, so opening it runs no code),
                       no optimizer for one that resumes by replaying the history
      status.json      evaluations done, retried evaluations, finished or not, resumable or not
      evaluations.json per-step agents: the current policy acting deterministically, at every checkpoint
      lock             held (flock) by the process that runs in the folder

Whole files are written atomically (a temporary file renamed over the old one), so a kill never
leaves a half-written config, best or checkpoint. The history is appended; on resume it is cut
back to the checkpoint, so no evaluation before the checkpoint is lost and none after it counted
twice; a folder killed before its first checkpoint resumes from the start. A checkpoint is an
``.npz`` read with pickles refused (optimizers/saved_state.py), whose members carry their CRC-32:
a damaged one (a garbled disk, a partial copy) is refused, and so is the ``checkpoint.pkl`` of
an older bsr-gym (a pickle can run code when it is opened). One process at a time owns a folder: a second is refused while the first lives, and
the kernel drops the lock of a process that dies, so no lock is ever stale.
"""
from __future__ import annotations

import dataclasses
import fcntl
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from bsr_gym.optimizers import saved_state

FORMAT = "bsr-gym-run/1"
CHECKPOINT = "checkpoint.npz"
_PICKLED_CHECKPOINT = "checkpoint.pkl"  # what older versions wrote: refused, never unpickled
# One row per evaluation (per episode for a per-step agent), all "so far": elapsed = wall seconds,
# steps = simulation steps, cpu = CPU seconds of the run's processes (the driver's and its workers':
# on a shared machine the measure of cost that other work does not inflate).
HISTORY_FIELDS = ("index", "fitness", "best", "elapsed", "steps", "cpu")
HISTORY_DTYPE = np.dtype([("index", np.int64), ("fitness", float), ("best", float), ("elapsed", float),
                          ("steps", np.int64), ("cpu", float)])
# A per-step agent's policy acting deterministically for one episode, at every checkpoint and at the
# end (its episodes in history.csv are samples of a stochastic policy): when, and its return.
EVALUATION_FIELDS = ("episodes", "steps", "elapsed", "cpu", "return")
# columns of older folders, and what the missing ones read as: unknown (steps -1, cpu NaN)
_OLDER_FIELDS = (HISTORY_FIELDS[:4], HISTORY_FIELDS[:5])
_UNKNOWN = {"steps": -1, "cpu": np.nan}


def current_history(rows: np.ndarray) -> np.ndarray:
    """``rows`` in :data:`HISTORY_DTYPE` (from a checkpoint written before a column: that column unknown)."""
    if rows.dtype == HISTORY_DTYPE:
        return rows
    current = np.zeros(len(rows), dtype=HISTORY_DTYPE)
    for name, value in _UNKNOWN.items():
        current[name] = value
    for name in rows.dtype.names:
        current[name] = rows[name]
    return current


def jsonable(value: Any) -> Any:
    """JSON for dataclasses, numpy arrays and scalars (and str() for anything else)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write a whole file so that a kill or a full disk leaves either the old file or the new one."""
    write_via(path, lambda temporary: _write_new(temporary, data.encode() if isinstance(data, str) else data))


def write_via(path: str | os.PathLike, write) -> None:
    """``write(temporary)`` (any writer that takes a path: SB3's save, matplotlib's, imageio's), then
    the file renamed to ``path``. A symlink planted at either name is replaced, never written
    through: nothing a run writes lands outside its folder."""
    path = Path(path)
    temporary = path.with_name(path.name + ".tmp")
    try:
        temporary.unlink(missing_ok=True)  # a link left there is removed itself, not what it names
        write(temporary)
        os.replace(temporary, path)  # a rename replaces a symlink at path, it does not follow it
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def _write_new(path: Path, data: bytes) -> None:
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    with os.fdopen(descriptor, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())


def _open_no_follow(path: Path, flags: int, mode: str):
    """``path`` opened without following a symlink (an OSError names it if it is one)."""
    try:
        return os.fdopen(os.open(path, flags | os.O_NOFOLLOW, 0o644), mode)
    except OSError as error:
        if path.is_symlink():
            raise ValueError(f"{path} is a symbolic link; a run writes only its own files in its folder") from None
        raise error


def check_same_run(saved: dict, asked: dict) -> None:
    """A ValueError unless a run folder's configuration (``saved``) is the run now asked for: a
    resume must continue the same search (the one-step driver and the per-step agents both ask)."""
    normal = json.loads(json.dumps(asked, default=jsonable))
    different = [k for k in ("env_id", "optimizer", "seed", "budget", "steps", "hyperparameters", "env_kwargs")
                 if saved.get(k) != normal.get(k)]
    if different:
        raise ValueError("cannot resume: the run folder was started with different "
                         + ", ".join(f"{k} ({saved.get(k)!r}, now {normal.get(k)!r})" for k in different))


def _rows(history: np.ndarray) -> str:
    return "".join(",".join(repr(v.item()) for v in row) + "\n" for row in history)


class RunFolder:
    """Reads and writes one run's folder (see the module docstring)."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)

    @classmethod
    def create(cls, path: str | os.PathLike, config: dict) -> "RunFolder":
        """A new run folder, locked by this process. An existing folder must be empty: a run
        never writes among files it did not make."""
        folder = cls(path)
        if (folder.path / "config.json").exists():
            raise ValueError(f"{folder.path} already holds a run; resume it (--resume) or choose another folder")
        if folder.path.exists() and (not folder.path.is_dir() or any(folder.path.iterdir())):
            raise ValueError(f"{folder.path} is not an empty folder; a run writes only into a new or empty one")
        folder.path.mkdir(parents=True, exist_ok=True)
        folder.lock()
        write_atomic(folder.path / "config.json", json.dumps({"format": FORMAT, **config}, indent=2, default=jsonable))
        write_atomic(folder.path / "history.csv", ",".join(HISTORY_FIELDS) + "\n")
        return folder

    def _read(self, name: str, what: str, missing: str, parse):
        """``parse(path)`` of one file of the folder; a missing or unparsable file is a ValueError."""
        path = self.path / name
        if not path.is_file():
            raise ValueError(f"{self.path} {missing}")
        try:
            return parse(path)
        except Exception as error:  # json, csv and npz raise many types on garbage
            raise ValueError(f"{path} is not a readable bsr-gym {what} ({type(error).__name__}: {error})") from None

    @property
    def config(self) -> dict:
        config = self._read("config.json", "run configuration", "is not a bsr-gym run folder: it has no config.json",
                            lambda path: json.loads(path.read_text()))
        if not isinstance(config, dict) or config.get("format") != FORMAT:
            raise ValueError(f"{self.path / 'config.json'} is not a bsr-gym run configuration (expected format {FORMAT!r})")
        return config

    def append_history(self, rows: np.ndarray) -> None:
        with _open_no_follow(self.path / "history.csv", os.O_WRONLY | os.O_APPEND, "a") as handle:
            handle.write(_rows(rows))

    def rewrite_history(self, history: np.ndarray) -> None:
        write_atomic(self.path / "history.csv", ",".join(HISTORY_FIELDS) + "\n" + _rows(history))

    def history(self) -> np.ndarray:
        def parse(path: Path) -> np.ndarray:
            lines = path.read_text().splitlines()
            header = tuple(lines[0].split(",")) if lines else ()
            if header not in (HISTORY_FIELDS, *_OLDER_FIELDS):
                raise ValueError(f"expected the columns {','.join(HISTORY_FIELDS)}")
            missing = tuple(float(_UNKNOWN[name]) for name in HISTORY_FIELDS[len(header):])
            rows = [tuple(float(v) for v in line.split(",")) + missing for line in lines[1:] if line]
            return np.array(rows, dtype=HISTORY_DTYPE)

        return self._read("history.csv", "history", "is not a bsr-gym run folder: it has no history.csv", parse)

    def write_best(self, fitness: float, x: np.ndarray | None, info: dict, controller: Any) -> None:
        """The best so far; ``x`` is None for a per-step agent (its controller is its policy file)."""
        best = {"fitness": fitness, "x": None if x is None else np.asarray(x).tolist(), "info": info, "controller": controller}
        write_atomic(self.path / "best.json", json.dumps(best, indent=1, default=jsonable))

    def write_evaluations(self, rows: list[tuple]) -> None:
        """A per-step agent's deterministic evaluations so far: (episodes, steps, elapsed, cpu, return) rows."""
        columns = {name: [row[k] for row in rows] for k, name in enumerate(EVALUATION_FIELDS)}
        write_atomic(self.path / "evaluations.json", json.dumps(columns, default=jsonable))

    def evaluations(self) -> dict:
        """{column: values} of :meth:`write_evaluations` (every column empty for a run that has none)."""
        if not (self.path / "evaluations.json").is_file():
            return {name: [] for name in EVALUATION_FIELDS}
        return self._read("evaluations.json", "evaluations", "", lambda path: json.loads(path.read_text()))

    def best(self) -> dict:
        return self._read("best.json", "best controller", "has no best.json yet", lambda path: json.loads(path.read_text()))

    def status(self) -> dict:
        """What status.json says ({} before the first one)."""
        if not (self.path / "status.json").is_file():
            return {}
        return self._read("status.json", "status", "", lambda path: json.loads(path.read_text()))

    @property
    def finished(self) -> bool:
        """Whether the run reached its budget (what scripts check before starting or resuming it)."""
        return bool(self.status().get("finished"))

    def write_status(self, **status: Any) -> None:
        write_atomic(self.path / "status.json", json.dumps(status, default=jsonable))

    def write_checkpoint(self, state: dict) -> None:
        """``state`` as data (optimizers/saved_state.py); raises :class:`saved_state.NotData` for a
        value that is not data, and nothing is written then."""
        write_atomic(self.path / CHECKPOINT, saved_state.dumps({"format": FORMAT, **state}))

    @property
    def has_checkpoint(self) -> bool:
        return (self.path / CHECKPOINT).is_file() or (self.path / _PICKLED_CHECKPOINT).is_file()

    def checkpoint(self) -> dict:
        if not (self.path / CHECKPOINT).is_file() and (self.path / _PICKLED_CHECKPOINT).is_file():
            raise ValueError(f"{self.path / _PICKLED_CHECKPOINT} is a pickle, written by an older bsr-gym; bsr-gym "
                             "no longer opens pickles (one can run code when it is opened): start the run again in a "
                             "new folder (this one's history.csv and best.json stay readable)")
        state = self._read(CHECKPOINT, "checkpoint", "has no checkpoint to resume from",
                           lambda path: saved_state.loads(path.read_bytes()))
        if not isinstance(state, dict) or state.get("format") != FORMAT:
            raise ValueError(f"{self.path / CHECKPOINT} is not a bsr-gym checkpoint (expected format {FORMAT!r})")
        return state

    def lock(self) -> None:
        """Own the folder for as long as this process lives (or until :meth:`unlock`); a ValueError if
        another live process owns it."""
        handle = _open_no_follow(self.path / "lock", os.O_RDWR | os.O_CREAT, "r+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            owner = handle.read().strip() or "another process"
            handle.close()
            raise ValueError(f"{self.path} is in use by {owner}; wait for it to end or stop it first") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"process {os.getpid()}\n")
        handle.flush()
        self._lock = handle

    def unlock(self) -> None:
        handle = getattr(self, "_lock", None)
        if handle is not None:
            handle.close()  # closing drops the flock
            self._lock = None
