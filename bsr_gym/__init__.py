"""bsr-gym: Gymnasium environments for automatic motion synthesis with BSR controllers.

Importing the package registers every env (``gym.make("BSR/MrJelloJump-v0")``).
"""
import os as _os
import sys as _sys


def _import_pybullet_quietly() -> None:
    """PyBullet prints its build time to the process's stderr on import, from C: on every command,
    once per worker and into the middle of progress bars. Import it with that stream shut."""
    if "pybullet" in _sys.modules:
        return
    _sys.stderr.flush()
    saved = _os.dup(2)
    try:
        with open(_os.devnull, "w") as null:
            _os.dup2(null.fileno(), 2)
            import pybullet  # noqa: F401
    finally:
        _os.dup2(saved, 2)
        _os.close(saved)


_import_pybullet_quietly()

from bsr_gym.envs import CONTROL_SPECS, ENV_SPECS, control_twin, register_all  # noqa: E402

__version__ = "0.1.0"
__all__ = ["CONTROL_SPECS", "ENV_SPECS", "control_twin", "register_all", "__version__"]

register_all()
