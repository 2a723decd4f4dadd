"""Which physics engines this installation has, and the one a figure runs on by default.

PyBullet is the reference engine, but its wheels stop at Python 3.11 (on 3.12+ it builds from
source, or fails without a compiler), so it may be missing: the package then imports, runs the
rod figures on MuJoCo and the mass-spring figures on numba, and a PyBullet-only feature (the URDF
robots, the GUI, drawing frames) says in one line what it needs.
"""
from __future__ import annotations

import os
import sys
import warnings


def _import_pybullet_quietly():
    """PyBullet prints its build time to the process's stderr on import, from C: on every command,
    once per worker and into the middle of progress bars. Import it with that stream shut; None if
    it is not installed."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            import pybullet
        return pybullet
    except ImportError:
        return None
    finally:
        os.dup2(saved, 2)
        os.close(saved)


pybullet = _import_pybullet_quietly()
HAS_PYBULLET = pybullet is not None
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"  # MuJoCo's renderer reads it on import: headless, EGL rather than a window


# the one piece of advice for a missing PyBullet, in the README, the errors and the docs alike
PYBULLET_ADVICE = (f"pip install 'bsr-gym[pybullet]': wheels for Python <= 3.11, a build from source with a C++ "
                   f"compiler on Python {sys.version_info.major}.{sys.version_info.minor}")


class EngineWarning(UserWarning):
    """Said once per process and kind of figure: which engine runs it, when the reference one is missing."""


_WARNED: set[str] = set()


class MissingEngine(ImportError):
    """A feature needs an engine that is not installed."""


def require_pybullet(feature: str) -> None:
    """Raise :class:`MissingEngine` naming ``feature`` if PyBullet is not installed."""
    if not HAS_PYBULLET:
        raise MissingEngine(f"{feature} needs PyBullet, which is not installed ({PYBULLET_ADVICE}); the rod "
                            "figures and URDF robots of your own run on backend='mujoco' and the mass-spring figures "
                            "on backend='numba' without it")


FALLBACKS = {"articulated": ("mujoco", "MuJoCo, whose motions and fitnesses are its own, not the reference's "
                                          "(docs/backends.md)"),
             "mass_spring": ("numba", "numba, the same physics as PyBullet's compiled (motions equal to 3e-8 m)")}


def installed(backend: str) -> bool:
    """Whether the engine ``backend`` ("pybullet", "mujoco", "numba") is installed here."""
    from importlib.util import find_spec

    return HAS_PYBULLET if backend == "pybullet" else find_spec(backend) is not None


def default_backend(kind: str) -> str:
    """The engine a figure of ``kind`` ("articulated" or "mass_spring") runs on when none is named:
    PyBullet where installed, else MuJoCo (rods) or numba (lattices)."""
    return "pybullet" if HAS_PYBULLET else FALLBACKS[kind][0]


def say_fallback(kind: str) -> None:
    """Once per process and kind, an :class:`EngineWarning` that a figure made without a ``backend``
    runs on another engine than PyBullet, the reference (called once the env is made)."""
    if HAS_PYBULLET or kind in _WARNED:
        return
    _WARNED.add(kind)
    figures = "the rod figures" if kind == "articulated" else "the mass-spring figures"
    warnings.warn(f"PyBullet is not installed: {figures} run on {FALLBACKS[kind][1]}; {PYBULLET_ADVICE}",
                  EngineWarning, stacklevel=3)
