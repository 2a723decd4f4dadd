"""bsr-gym: Gymnasium environments for automatic motion synthesis with BSR controllers.

Importing the package registers every env (``gym.make("BSR/MrJelloJump-v0")``).
"""
from bsr_gym.envs import CONTROL_SPECS, ENV_SPECS, control_twin, register_all

__version__ = "0.1.0"
__all__ = ["CONTROL_SPECS", "ENV_SPECS", "control_twin", "register_all", "__version__"]

register_all()
