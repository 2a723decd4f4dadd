"""Which physics engines this installation has, and the one a figure runs on by default.

PyBullet is the reference engine, but its wheels stop at Python 3.11 (on 3.12+ it builds from
source, or fails without a compiler), so it may be missing: the package then imports, runs the
rod figures on MuJoCo and the mass-spring figures on numba, and a PyBullet-only feature (the URDF
robots, the GUI, drawing frames) says in one line what it needs.
"""
from __future__ import annotations

import os
import sys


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


class MissingEngine(ImportError):
    """A feature needs an engine that is not installed."""


def require_pybullet(feature: str) -> None:
    """Raise :class:`MissingEngine` naming ``feature`` if PyBullet is not installed."""
    if not HAS_PYBULLET:
        raise MissingEngine(f"{feature} needs PyBullet, which is not installed (pip install pybullet: wheels for "
                            f"Python <= 3.11, Python {sys.version_info.major}.{sys.version_info.minor} here); the rod "
                            "figures and URDF robots of your own run on backend='mujoco' and the mass-spring figures "
                            "on backend='numba' without it")


def default_backend(kind: str) -> str:
    """The engine a figure of ``kind`` ("articulated" or "mass_spring") runs on when none is named:
    PyBullet where installed, else MuJoCo (rods) or numba (lattices)."""
    return "pybullet" if HAS_PYBULLET else {"articulated": "mujoco", "mass_spring": "numba"}[kind]
