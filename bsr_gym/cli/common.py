"""What every bsr-gym command shares: errors as one line, KEY=VALUE options, output checks, frames."""
from __future__ import annotations

import argparse
import ast
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

DEFAULT_BUDGET = 1000  # evaluations of a train without --budget or --steps
DEFAULT_OPTIMIZER = "sphc-random"


class OneLineParser(argparse.ArgumentParser):
    """An argument the parser refuses (an unknown option, a choice not offered, a value of the wrong
    type) is one line on stderr and exit status 2, as every other refusal of the command; the usage
    is one ``--help`` away instead of printed before it."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def key_values(pairs: list[str], flag: str) -> dict:
    """KEY=VALUE pairs, values read as Python literals where they parse."""
    parsed = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise SystemExit(usage_error(f"{flag} expects KEY=VALUE, got {pair!r}"))
        try:
            parsed[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            parsed[key] = value
    return parsed


class Progress:
    """A run's progress from the moment the command started (its workers' start-up counted): a bar
    on a terminal; in a log (standard error not a terminal), one line at most every ``every``
    seconds and one at the end. Nothing is shown before the first result, so an error before it
    stays one line."""

    def __init__(self, total: int, initial: int, unit: str, desc: str, quiet: bool, every: float = 10.0) -> None:
        self.total, self.initial, self.unit, self.desc, self.every = total, initial, unit, desc, every
        self.quiet, self.started, self.shown_at, self.bar, self.n = quiet, time.perf_counter(), None, None, initial

    def update(self, n: int, best: float | None) -> None:
        self.n = n
        if self.quiet:
            return
        if not sys.stderr.isatty():
            now = time.perf_counter()
            if self.shown_at is None or now - self.shown_at >= self.every or n >= self.total:
                self.shown_at = now
                shown = "" if best is None else f", best {best:.4f}"
                print(f"{self.desc}: {n}/{self.total} {self.unit}s{shown}, {now - self.started:.1f} s", file=sys.stderr, flush=True)
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, initial=self.initial, dynamic_ncols=True, unit=self.unit, desc=self.desc)
            self.bar.start_t -= time.perf_counter() - self.started  # its rate and times count the start-up too
        if best is not None:
            self.bar.set_postfix(best=f"{best:.4f}", refresh=False)  # one refresh an update, by update()
        self.bar.update(n - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def usage_error(message: str) -> int:
    """``message`` on one line of standard error (whatever an exception said), and the status 2."""
    print(f"bsr-gym: error: {' '.join(message.split())}", file=sys.stderr)
    return 2


def frames_of(env_id: str, x, **env_kwargs) -> list[np.ndarray]:
    """Frames of one evaluation of ``x`` (env keywords as the run used them)."""
    env = gym.make(env_id, render_mode="rgb_array_list", **env_kwargs)
    env.reset(seed=0)
    env.step(np.asarray(x, float))
    frames = env.render()
    env.close()
    return frames


def check_output(path: str, overwrite: bool, suffixes: tuple[str, ...] = (".gif", ".mp4"),
                 flag: str = "--out") -> str | None:
    """Why a video, plot or page path cannot be written (before anything is simulated), or None."""
    if Path(path).suffix.lower() not in suffixes:
        return f"{flag} must end in {' or '.join(suffixes)}, got {path}"
    if Path(path).exists() and not overwrite:
        return f"{path} exists; pass --overwrite to replace it, or choose another {flag}"
    return None


def needs_viz() -> str | None:
    """Why videos and plots cannot be made here (the viz extra is missing), or None."""
    from importlib.util import find_spec

    missing = [name for name in ("imageio", "matplotlib") if find_spec(name) is None]
    return f"this needs the viz extra ({', '.join(missing)} missing): pip install 'bsr-gym[viz]'" if missing else None


