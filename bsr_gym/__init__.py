"""bsr-gym: Gymnasium environments for automatic motion synthesis with BSR controllers.

Importing the package registers every env (``gym.make("BSR/MrJelloJump-v0")``).
"""
import warnings

import bsr_gym.engines  # noqa: F401  (imports PyBullet quietly, when it is installed)
from bsr_gym.envs import CONTROL_SPECS, ENV_SPECS, control_twin, register_all  # noqa: E402

__version__ = "0.1.0"
__all__ = ["CONTROL_SPECS", "ENV_SPECS", "control_twin", "register_all", "__version__"]

register_all()
# A twin's v0 (and its policy-search env's) stays supported beside v1 (another interface; the RL
# study's records are on v0): gymnasium's "out of date" warning at every make of v0 would say otherwise.
warnings.filterwarnings("ignore", message=r".*The environment BSR/\w+(Control|Policy)-v0 is out of date",
                        category=DeprecationWarning)
