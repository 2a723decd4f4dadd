"""Every env id of the suite, registered by :func:`register_all`."""
from __future__ import annotations

import gymnasium as gym

# id -> (entry point, kwargs). One line per character-task pair.
ENV_SPECS: dict[str, tuple[str, dict]] = {
    "BSR/MrJelloJump-v0": ("bsr_gym.envs.mr_jello:MrJelloEnv", {"task": "jump"}),
    "BSR/MrJelloTumble-v0": ("bsr_gym.envs.mr_jello:MrJelloEnv", {"task": "tumble"}),
    "BSR/MrJelloShuffle-v0": ("bsr_gym.envs.mr_jello:MrJelloEnv", {"task": "shuffle"}),
    "BSR/CujoBound-v0": ("bsr_gym.envs.articulated:ArticulatedEnv", {"character": "cujo", "task": "bound"}),
    "BSR/RexWalk-v0": ("bsr_gym.envs.articulated:ArticulatedEnv", {"character": "rex", "task": "walk"}),
    "BSR/RexTurn-v0": ("bsr_gym.envs.articulated:ArticulatedEnv", {"character": "rex", "task": "turn"}),
    "BSR/BobBiped-v0": ("bsr_gym.envs.articulated:ArticulatedEnv", {"character": "bob", "task": "biped_walk", "controller": "sensor"}),
}


def register_all() -> None:
    for env_id, (entry_point, kwargs) in ENV_SPECS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=False)
