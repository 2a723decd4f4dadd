"""bsr-gym: Gymnasium environments for automatic motion synthesis with BSR controllers.

Importing the package registers every env (``gym.make("BSR/MrJelloJump-v0")``).
"""
import bsr_gym.engines  # noqa: F401  (imports PyBullet quietly, when it is installed)
from bsr_gym.envs import CONTROL_SPECS, ENV_SPECS, control_twin, register_all  # noqa: E402

__version__ = "0.1.0"
__all__ = ["CONTROL_SPECS", "ENV_SPECS", "control_twin", "register_all", "__version__"]

register_all()
