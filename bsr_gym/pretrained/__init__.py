"""Controllers found by studies/paper_reproduction/reproduce.py, shipped with the package, with their provenance.

    from bsr_gym import pretrained
    pretrained.names()                         # ['bob-biped', 'cujo-bound', ...]
    best = pretrained.for_env("BSR/RexWalk-v0")
    fitness, info = best.replay()              # the recorded fitness (best.matches(fitness), tested)

Each controller is one JSON file here: the env id and keywords it was found on (a Rex turn
carries the walk before it as ``prelude``), the vector, the fitness it scored, how it was found
(optimizer, seed, budget, evaluations and wall time), and the motion metrics and bars of
:mod:`bsr_gym.metrics` it met when it was shipped. ``SEQUENCES`` name controllers meant to be
played one after another as one motion.

A replay is its recorded fitness bit for bit with the BLAS kernels that recorded it (OpenBLAS's
SkylakeX kernels, its own choice on a CPU with AVX-512). With others the last bits may differ:
numpy's dot products go to OpenBLAS, whose kernels sum in different orders, and a machine may
choose them (``OPENBLAS_CORETYPE=Haswell`` is set on some machines where older OpenBLAS builds
fail; with it, 8 of the 30 shipped controllers differ, by up to 1.4e-12 relative, measured
2026-12-21 with benchmarks/blas_agreement.py). :meth:`Pretrained.matches` allows ``REPLAY_RTOL``
(1e-8): far above those last bits, far under what any change to the physics or a controller
moves a motion (tested). Nothing else in a motion depends on the CPU: numpy's CPU-dispatched
``exp``/``log``/``**`` (AVX-512 rounds them otherwise) are not used where a figure moves
(tests/test_portable_numerics.py); 10 controllers recorded before that was so were re-measured
(their ``provenance["remeasured"]``, studies/paper_reproduction/README.md).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from bsr_gym.registry import Registry

FOLDER = Path(__file__).parent
REPLAY_RTOL = 1e-8  # share of a recorded fitness a replay with other BLAS kernels may differ by (see above)
SEQUENCES = Registry("sequence", {"rex-walk-turn-walk": ("rex-walk", "rex-turn", "rex-walk-again"),
             # the same three motions searched on MuJoCo (studies/paper_reproduction/reproduce.py --backend mujoco)
             "rex-walk-turn-walk-mujoco": ("rex-walk-mujoco", "rex-turn-mujoco", "rex-walk-again-mujoco"),
             # the same three as sensor BSR controllers (studies/sensor_sequence/sensor_sequence.py)
             "rex-walk-turn-walk-sensor": ("rex-walk-sensor", "rex-turn-sensor", "rex-walk-again-sensor")})


@dataclass(frozen=True)
class Pretrained:
    """A shipped controller; :meth:`replay` plays it on its env."""

    name: str
    env_id: str
    env_kwargs: dict
    x: np.ndarray
    fitness: float
    provenance: dict
    metrics: dict
    checks: list  # [says, passed, value, bar] per bar of its bar set, as shipped
    bars: str = "paper"  # bsr_gym.metrics.BAR_SETS: the paper's results, or "robust" (gaits that keep going)

    @property
    def engine(self) -> str:
        """The engine it was found on: its ``backend`` keyword, else PyBullet (every env's default then)."""
        return self.env_kwargs.get("backend", "pybullet")

    def unplayable(self) -> str | None:
        """Why this installation cannot play it as it was found, or None: its engine is missing, or
        its robot's files are (a URDF robot's ship inside PyBullet)."""
        from bsr_gym.characters import load_character
        from bsr_gym.engines import MissingEngine, installed

        if not installed(self.engine):
            return f"it was found on {self.engine}, which is not installed here"
        character = {**gym.spec(self.env_id).kwargs, **self.env_kwargs}.get("character")
        try:
            if isinstance(character, str):
                load_character(character)
        except MissingEngine:
            return "its robot's files ship inside PyBullet, which is not installed here"
        return None

    def make(self, **kwargs: Any) -> gym.Env:
        """Its env, made with the keywords it was found with (and ``kwargs``, e.g. render_mode)."""
        return gym.make(self.env_id, **{**self.env_kwargs, **kwargs})

    def matches(self, fitness: float) -> bool:
        """Whether ``fitness`` (a replay's) is the recorded one, to ``REPLAY_RTOL`` (see the module)."""
        return abs(fitness - self.fitness) <= REPLAY_RTOL * max(abs(self.fitness), 1.0)

    def replay(self, **kwargs: Any) -> tuple[float, dict]:
        """(fitness, info) of one evaluation on a fresh env."""
        env = self.make(**kwargs)
        env.reset(seed=0)
        _, fitness, _, _, info = env.step(self.x)
        env.close()
        return float(fitness), info


def names() -> list[str]:
    return sorted(path.stem for path in FOLDER.glob("*.json"))


def load(name: str) -> Pretrained:
    """The shipped controller ``name`` (see :func:`names`), or a ValueError listing them."""
    path = FOLDER / f"{name}.json"
    if not path.is_file():
        raise ValueError(f"no pretrained controller {name!r}; shipped: {', '.join(names()) or 'none'}")
    data = json.loads(path.read_text())
    kwargs = dict(data["env_kwargs"])
    if "prelude" in kwargs:
        kwargs["prelude"] = [np.array(v, float) for v in kwargs["prelude"]]
    return Pretrained(name, data["env_id"], kwargs, np.array(data["x"], float), float(data["fitness"]),
                      data["provenance"], data["metrics"], data["checks"], data.get("bars", "paper"))


def on_this_install(shipped: Pretrained) -> tuple[Pretrained, str | None]:
    """What this installation plays for ``shipped``, and a line to say before it plays (or None): the
    controller itself where it plays as it was found; else its variant found on the engine at hand
    (``NAME-mujoco``, which replays to its own record); else itself on the engine at hand, saying
    that its fitness there is not its record. A figure this installation cannot make at all is left
    to the env, which says what it needs."""
    from bsr_gym.engines import PYBULLET_ADVICE, installed

    reason = shipped.unplayable()
    if reason is None:
        return shipped, None
    variant = f"{shipped.name}-mujoco"
    if variant in names() and load(variant).unplayable() is None:
        return load(variant), f"{shipped.name}: {reason}; playing {variant}, the same task searched on MuJoCo"
    if installed(shipped.engine):  # its engine is here but its figure is not: the env says what it needs
        return shipped, None
    return shipped, (f"{shipped.name}: {reason}, so its fitness below is another engine's, not its record "
                     f"({PYBULLET_ADVICE})")


def for_env(env_id: str) -> Pretrained:
    """The shipped controller of ``env_id`` with its default keywords (the first of a sequence)."""
    for name in names():
        data = json.loads((FOLDER / f"{name}.json").read_text())
        if data["env_id"] == env_id and data.get("default", True):
            return load(name)
    shipped = sorted({json.loads(p.read_text())["env_id"] for p in FOLDER.glob("*.json")})
    raise ValueError(f"no pretrained controller for {env_id!r}; shipped for: {', '.join(shipped) or 'none'}")


def save(name: str, env_id: str, env_kwargs: dict, x: np.ndarray, fitness: float, provenance: dict, report,
         default: bool = True, bars: str = "paper") -> Path:
    """Write a controller file (studies/paper_reproduction/reproduce.py --ship). ``report``: its :class:`MotionReport`."""
    kwargs = dict(env_kwargs)
    if "prelude" in kwargs:
        kwargs["prelude"] = [np.asarray(v, float).tolist() for v in kwargs["prelude"]]
    data = {"env_id": env_id, "env_kwargs": kwargs, "default": default, "bars": bars, "fitness": float(fitness),
            "provenance": provenance, "metrics": report.metrics,
            "checks": [[says, ok, value, bar] for says, ok, value, bar in report.checks],
            "x": np.asarray(x, float).tolist()}
    path = FOLDER / f"{name}.json"
    path.write_text(json.dumps(data, indent=1) + "\n")
    return path
