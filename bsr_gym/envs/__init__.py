"""Every env id of the suite, registered by :func:`register_all`."""
from __future__ import annotations

import gymnasium as gym
from gymnasium.envs.registration import get_env_id, parse_env_id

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
# BSR/RexWalkControl-v0, same kwargs; and a policy-search env (bsr_gym.envs.policy_search):
# BSR/RexWalkPolicy-v0, whose action is the weights of a neural policy for the twin
# (neuroevolution through every optimizer). Their ids keep the one-step env's version.
_TWIN_ENTRY_POINTS = {
    "bsr_gym.envs.mr_jello:MrJelloEnv": "bsr_gym.envs.per_step:MrJelloControlEnv",
    "bsr_gym.envs.mr_jello:MassSpringEnv": "bsr_gym.envs.per_step:MrJelloControlEnv",
    "bsr_gym.envs.articulated:ArticulatedEnv": "bsr_gym.envs.per_step:ArticulatedControlEnv",
}
_POLICY_ENTRY_POINT = "bsr_gym.envs.policy_search:PolicySearchEnv"
_TWIN, _POLICY = "Control", "Policy"  # what a twin's and a policy env's names add to the one-step env's


def _named(env_id: str, suffix: str) -> str:
    """``env_id`` with ``suffix`` after its name, its namespace and version kept (gymnasium's parser)."""
    namespace, name, version = _parsed(env_id)
    return get_env_id(namespace, name + suffix, version)


def _one_step_of(env_id: str) -> str:
    """The one-step env id a twin id was made from (itself for any other id)."""
    namespace, name, version = _parsed(env_id)
    return get_env_id(namespace, name[: -len(_TWIN)], version) if name.endswith(_TWIN) else env_id


def _parsed(env_id: str) -> tuple[str | None, str, int | None]:
    try:
        return parse_env_id(env_id)
    except gym.error.Error:
        raise ValueError(f"{env_id!r} is not an env id; expected NAMESPACE/Name-vN, e.g. BSR/RexWalk-v0") from None


def _policy_of(twin: str) -> tuple[str, tuple[str, dict]]:
    """(id, spec) of the policy-search env that searches policies for ``twin`` (its version's)."""
    return _named(_one_step_of(twin), _POLICY), (_POLICY_ENTRY_POINT, {"twin": twin})


def derived_specs(one_step: dict[str, tuple[str, dict]]) -> tuple[dict, dict]:
    """The twins' and the policy-search envs' specs of the one-step envs ``one_step`` (id -> spec)."""
    twins = {_named(env_id, _TWIN): (_TWIN_ENTRY_POINTS[entry_point], kwargs)
             for env_id, (entry_point, kwargs) in one_step.items()}
    return twins, dict(map(_policy_of, twins))


CONTROL_SPECS, POLICY_SPECS = derived_specs(ENV_SPECS)

# Later versions of every twin: version -> the keywords it changes (each twin's docstring says why,
# in its version history). v0 stays as it was: the RL study's records were made on it.
TWIN_VERSIONS: dict[int, dict] = {
    1: {"command_tau": 0.05},  # the commands follow the actions through the BSR controllers' lag
}


def later_twin_specs(twins: dict[str, tuple[str, dict]]) -> dict[str, tuple[str, dict]]:
    """The specs of the later versions (:data:`TWIN_VERSIONS`) of the v0 twins among ``twins``, and
    of a policy-search env of each (``BSR/RexWalkPolicy-v1`` searches policies for ``BSR/RexWalkControl-v1``)."""
    later = {}
    for env_id, (entry_point, kwargs) in twins.items():
        namespace, name, version = _parsed(env_id)
        if version != 0:  # the twin of a later one-step env is that env's own, at its version
            continue
        for version, changes in TWIN_VERSIONS.items():
            twin = get_env_id(namespace, name, version)
            later[twin] = (entry_point, {**kwargs, **changes})
            later.update([_policy_of(twin)])
    return later


LATER_TWIN_SPECS = later_twin_specs(CONTROL_SPECS)  # the twins' later versions and their policy-search envs


def is_articulated(env_id: str) -> bool:
    """Whether an id's env is of an articulated figure (rods or a URDF robot: preludes, scenarios,
    robustness), not of a mass-spring lattice."""
    import gymnasium as gym

    return gym.spec(env_id).entry_point in ("bsr_gym.envs.articulated:ArticulatedEnv",
                                            "bsr_gym.envs.per_step:ArticulatedControlEnv")


def policy_env(env_id: str) -> str:
    """The id of the policy-search env of a one-step env or of its twin (BSR/RexWalkPolicy-v0)."""
    one_step = _one_step_of(env_id)
    policy = _named(one_step, _POLICY)
    if not _registered(policy, _POLICY_ENTRY_POINT):
        raise ValueError(f"{env_id!r} has no policy-search env; twins: {', '.join(CONTROL_SPECS)}")
    return policy


def control_twin(env_id: str) -> str:
    """The id of the per-step twin of a one-step env id."""
    twin = _named(env_id, _TWIN)
    if not is_twin(twin):
        raise ValueError(f"{env_id!r} has no per-step twin; one-step envs: {', '.join(ENV_SPECS)}")
    return twin


def is_twin(env_id: str) -> bool:
    """Whether ``env_id`` is registered as a per-step twin (any version)."""
    return _registered(env_id, *_TWIN_ENTRY_POINTS.values())


def _registered(env_id: str, *entry_points: str) -> bool:
    """Whether ``env_id`` is registered with one of ``entry_points`` (ours, or a registration of the same kind)."""
    return env_id in gym.registry and gym.registry[env_id].entry_point in entry_points


def register_all(one_step: dict[str, tuple[str, dict]] | None = None) -> None:
    """Register the one-step envs ``one_step`` (default: :data:`ENV_SPECS`), their twins and their
    policy-search envs; ids already registered are left as they are."""
    one_step = ENV_SPECS if one_step is None else one_step
    twins, policies = derived_specs(one_step)
    for env_id, (entry_point, kwargs) in {**one_step, **twins, **later_twin_specs(twins), **policies}.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=False)
