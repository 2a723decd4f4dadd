"""Every env id of the suite, registered by :func:`register_all`."""
from __future__ import annotations

import gymnasium as gym

# id -> (entry point, kwargs). One line per character-task pair.
ENV_SPECS: dict[str, tuple[str, dict]] = {
    "BSR/MrJelloJump-v0": ("bsr_gym.envs.mr_jello:MrJelloEnv", {"task": "jump"}),
    "BSR/MrJelloTumble-v0": ("bsr_gym.envs.mr_jello:MrJelloEnv", {"task": "tumble"}),
    "BSR/MrJelloShuffle-v0": ("bsr_gym.envs.mr_jello:MrJelloEnv", {"task": "shuffle"}),
    # the paper's future work: a longer lattice (characters/data/worm.json), 8 s of a periodic 1 s script
    "BSR/WormCrawl-v0": ("bsr_gym.envs.mr_jello:MassSpringEnv",
                         {"character": "worm", "task": "crawl", "n_steps": 1920, "t_per": 1.0}),
    "BSR/CujoBound-v0": ("bsr_gym.envs.articulated:ArticulatedEnv", {"character": "cujo", "task": "bound"}),
    "BSR/RexWalk-v0": ("bsr_gym.envs.articulated:ArticulatedEnv", {"character": "rex", "task": "walk"}),
    "BSR/RexTurn-v0": ("bsr_gym.envs.articulated:ArticulatedEnv", {"character": "rex", "task": "turn"}),
    "BSR/BobBiped-v0": ("bsr_gym.envs.articulated:ArticulatedEnv", {"character": "bob", "task": "biped_walk", "controller": "sensor"}),
    # robots from the URDF files that ship in pybullet_data (bsr_gym/characters/data)
    "BSR/A1Walk-v0": ("bsr_gym.envs.articulated:ArticulatedEnv", {"character": "unitree_a1", "task": "walk"}),
    "BSR/LaikagoWalk-v0": ("bsr_gym.envs.articulated:ArticulatedEnv", {"character": "laikago", "task": "walk"}),
    "BSR/MiniCheetahWalk-v0": ("bsr_gym.envs.articulated:ArticulatedEnv", {"character": "mini_cheetah", "task": "walk"}),
}

# Every one-step env has a per-step control twin (bsr_gym.envs.per_step): BSR/RexWalk-v0 ->
# BSR/RexWalkControl-v0, same kwargs.
_TWIN_ENTRY_POINTS = {
    "bsr_gym.envs.mr_jello:MrJelloEnv": "bsr_gym.envs.per_step:MrJelloControlEnv",
    "bsr_gym.envs.mr_jello:MassSpringEnv": "bsr_gym.envs.per_step:MrJelloControlEnv",
    "bsr_gym.envs.articulated:ArticulatedEnv": "bsr_gym.envs.per_step:ArticulatedControlEnv",
}
CONTROL_SPECS: dict[str, tuple[str, dict]] = {
    env_id.replace("-v0", "Control-v0"): (_TWIN_ENTRY_POINTS[entry_point], kwargs)
    for env_id, (entry_point, kwargs) in ENV_SPECS.items()
}

# ... and a policy-search env (bsr_gym.envs.policy_search): BSR/RexWalkPolicy-v0, whose action is
# the weights of a neural policy for BSR/RexWalkControl-v0 (neuroevolution through every optimizer).
POLICY_SPECS: dict[str, tuple[str, dict]] = {
    env_id.replace("-v0", "Policy-v0"): ("bsr_gym.envs.policy_search:PolicySearchEnv",
                                         {"twin": env_id.replace("-v0", "Control-v0")})
    for env_id in ENV_SPECS
}


def is_articulated(env_id: str) -> bool:
    """Whether an id's env is of an articulated figure (rods or a URDF robot: preludes, scenarios,
    robustness), not of a mass-spring lattice."""
    import gymnasium as gym

    return gym.spec(env_id).entry_point in ("bsr_gym.envs.articulated:ArticulatedEnv",
                                            "bsr_gym.envs.per_step:ArticulatedControlEnv")


def policy_env(env_id: str) -> str:
    """The id of the policy-search env of a one-step env or of its twin (BSR/RexWalkPolicy-v0)."""
    one_step = env_id.replace("Control-v0", "-v0")
    if one_step not in ENV_SPECS:
        raise ValueError(f"{env_id!r} has no policy-search env; twins: {', '.join(CONTROL_SPECS)}")
    return one_step.replace("-v0", "Policy-v0")


def control_twin(env_id: str) -> str:
    """The id of the per-step twin of a one-step env id."""
    twin = env_id.replace("-v0", "Control-v0")
    if twin not in CONTROL_SPECS:
        raise ValueError(f"{env_id!r} has no per-step twin; one-step envs: {', '.join(ENV_SPECS)}")
    return twin


def register_all() -> None:
    for env_id, (entry_point, kwargs) in {**ENV_SPECS, **CONTROL_SPECS, **POLICY_SPECS}.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=False)
