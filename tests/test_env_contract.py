"""The one-step env contract (docs/envs.md), for every registered env."""
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bsr_gym
import bsr_gym.envs
from tests.conftest import ENV_IDS


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings are failures here
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env(env_id):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(env.unwrapped, warn=True)
    assert not [w for w in caught if "stable_baselines3" in str(w.filename)], [str(w.message) for w in caught]
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_step_contract(env_id, rng):
    env = gym.make(env_id)
    size = env.unwrapped.genome.size
    assert env.action_space == gym.spaces.Box(-1, 1, (size,), np.float32)
    obs, info = env.reset(seed=3)
    assert obs in env.observation_space
    obs2, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert type(reward) is float and np.isfinite(reward)
    assert terminated is True and truncated is False
    assert obs2 in env.observation_space
    assert info["diverged"] is False and 0 < info["steps"] <= env.unwrapped.n_steps
    assert info["com_path"].ndim == 2 and info["com_path"].shape[1] == 3
    # another step without reset is another full evaluation from the same start
    action = rng.uniform(-1, 1, size)
    assert env.step(action)[1] == env.step(action)[1]
    with pytest.raises(ValueError, match=rf"\({size},\)"):
        env.step(np.zeros(size + 1))
    env.close()


def test_string_entry_point_registers():
    out = subprocess.run(
        [sys.executable, "-c", "import gymnasium as gym; e = gym.make('bsr_gym:BSR/MrJelloJump-v0'); print(e.action_space.shape)"],
        capture_output=True, text=True, check=True,
    )
    assert "(250,)" in out.stdout


@pytest.mark.parametrize("env_id", ["BSR/MrJelloJump-v0", "BSR/RexWalk-v0", "BSR/BobBiped-v0"])
def test_determinism_same_env_fresh_env_and_other_process(env_id, rng):
    env = gym.make(env_id)
    env.reset(seed=0)
    size = env.action_space.shape[0]
    # a controller that keeps the motion going the whole episode is the harder case
    action = (rng.uniform(-1, 1, size) * 0.3).astype(np.float32)
    first = env.step(action)[1]
    env.step(rng.uniform(-1, 1, size))  # an unrelated evaluation in between changes nothing
    assert env.step(action)[1] == first
    fresh = gym.make(env_id)
    fresh.reset(seed=99)
    assert fresh.step(action)[1] == first
    code = (
        "import sys, numpy as np, gymnasium as gym, bsr_gym\n"
        "a = np.frombuffer(bytes.fromhex(sys.argv[2]), np.float32)\n"
        "e = gym.make(sys.argv[1]); e.reset()\n"
        "print(repr(e.step(a)[1]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code, env_id, action.tobytes().hex()], capture_output=True, text=True, check=True)
    assert float(out.stdout.strip().splitlines()[-1]) == first


ARTICULATED = [e for e in ENV_IDS if bsr_gym.envs.is_articulated(e)]


@pytest.mark.parametrize("env_id, kwargs", [(e, {}) for e in ARTICULATED] + [("BSR/BobBiped-v0", {"controller": "time"})])
def test_a_motion_does_not_depend_on_where_the_one_before_ended(env_id, kwargs):
    """Short motions end with the feet where the next one starts them: PyBullet's remembered contacts
    (warm-start impulses) must not carry over. Every evaluation equals a fresh env's, and so does
    every episode of the twin."""
    env = gym.make(env_id, horizon=0.6, **kwargs)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, 0.3, (4, env.action_space.shape[0]))
    for action in actions:
        again = [env.step(action)[1] for _ in range(2)]
        fresh = gym.make(env_id, horizon=0.6, **kwargs)
        fresh.reset(seed=0)
        assert again == [fresh.step(action)[1]] * 2
    twin = gym.make(bsr_gym.control_twin(env_id), horizon=0.6, **kwargs)
    moves = rng.uniform(-1, 1, (4, twin.action_space.shape[0])).astype(np.float32)
    returns = []
    for _ in range(3):
        twin.reset(seed=0)
        total, done, k = 0.0, False, 0
        while not done:
            _, reward, terminated, truncated, _ = twin.step(moves[k % 4])
            total, done, k = total + reward, terminated or truncated, k + 1
        returns.append(total)
    assert len(set(returns)) == 1


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.zeros(249), "shape (249,)"),
        (np.zeros((2, 250)), "shape (2, 250)"),
        ("not numbers", "cannot convert"),
        ([object()] * 250, "cannot convert"),
    ],
)
def test_bad_shapes_and_types_raise_value_error(jello, bad, message):
    with pytest.raises(ValueError) as error:
        jello.step(bad)
    text = str(error.value)
    assert message in text and "(250,)" in text and "MrJelloJump" in text


def test_non_finite_entries_are_named(jello):
    action = np.zeros(250)
    action[[3, 17]] = [np.nan, np.inf]
    with pytest.raises(ValueError, match=r"2 non-finite entries: \[3\]=nan, \[17\]=inf"):
        jello.step(action)


def test_out_of_range_values_are_clipped(jello, rng):
    action = rng.uniform(-1, 1, 250)
    wild = action * 5.0
    assert jello.step(wild)[1] == jello.step(np.clip(wild, -1, 1))[1]


def test_divergence_gives_finite_penalty():
    env = gym.make("BSR/MrJelloJump-v0", edge_stiffness=1e7, cross_stiffness=1e7)
    env.reset()
    action = np.random.default_rng(0).uniform(-1, 1, 250)
    _, reward, terminated, truncated, info = env.step(action)
    assert info["diverged"] is True and reward == env.unwrapped.task.diverged_fitness == -1.0
    assert terminated and not truncated and info["steps"] < 670
    # the env is still usable afterwards
    assert np.isfinite(env.step(np.zeros(250))[1])


def test_unknown_task_and_parameter_are_refused():
    with pytest.raises(ValueError, match="unknown task 'fly'; valid: jump, tumble, shuffle, crawl$"):
        gym.make("BSR/MrJelloJump-v0", task="fly")
    with pytest.raises(ValueError, match="edge_stiffness"):
        gym.make("BSR/MrJelloJump-v0", edge_stifness=3.0)


@pytest.mark.parametrize("env_id", ENV_IDS + list(bsr_gym.CONTROL_SPECS))
def test_vector_envs_stack_every_env(env_id):
    """Infos keep one shape whatever the motion did (a fall ends it early), so Gymnasium stacks them."""
    for mode in ("sync", "async"):
        envs = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, n_steps=60)
        envs.reset(seed=0)
        actions = np.stack([envs.single_action_space.sample() for _ in range(2)])
        actions[1] = -1.0  # another motion: a figure crouched to its limits falls or moves otherwise
        for _ in range(2):
            _, reward, terminated, truncated, info = envs.step(actions)
            assert reward.shape == (2,) and np.isfinite(reward).all()
        envs.close()


def _engine_started(env) -> bool:
    """Whether ``env`` (a one-step env or a twin) has started its simulator: a world or an engine."""
    motion = getattr(env.unwrapped, "motion_env", env.unwrapped)
    return bool(getattr(motion, "_stages", None)) or getattr(motion, "_body", None) is not None


@pytest.mark.parametrize("env_id", [*ENV_IDS, *bsr_gym.CONTROL_SPECS])
def test_making_an_env_starts_no_simulator_until_it_is_used(env_id):
    """What ``bsr-gym list`` reads (the spaces, the genome) is there at once; the simulator starts at
    the first reset or evaluation, and the motion is the same as ever (the pinned replays)."""
    env = gym.make(env_id)
    assert not _engine_started(env) and env.action_space.shape[0] > 0 and env.observation_space.shape
    env.reset(seed=0)
    env.step(env.action_space.sample())
    assert _engine_started(env)
    env.close()


@pytest.mark.parametrize("env_id", ["BSR/RexWalk-v0", "BSR/MrJelloJump-v0", "BSR/A1Walk-v0"])
def test_an_env_dropped_without_close_frees_its_physics_server(env_id):
    """A PyBullet client lives until it is disconnected (100 MB for a URDF robot): a world that is
    no longer referenced disconnects its own, and a closed one is not disconnected twice."""
    import gc

    from bsr_gym.engines import pybullet as p

    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    client = env.unwrapped.world.client
    assert p.isConnected(client)
    del env
    gc.collect()
    assert not p.isConnected(client)
    closed = gym.make(env_id)
    closed.reset(seed=0)
    world = closed.unwrapped.world
    closed.close()
    other = gym.make(env_id)  # may be given the closed one's client id
    other.reset(seed=0)
    del world, closed
    gc.collect()
    assert p.isConnected(other.unwrapped.world.client), "collecting a closed world leaves other clients alone"
    other.close()


def test_a_new_version_of_an_env_gets_its_own_twin_and_policy_env_ids():
    """The twin's and policy env's ids come from the one-step env's spec (its name and version),
    not from editing "-v0": a throwaway -v7 registers BSR/RexWalkControl-v7 and BSR/RexWalkPolicy-v7."""
    from bsr_gym.envs import ENV_SPECS, control_twin, policy_env, register_all

    ids = ["BSR/RexWalk-v7", "BSR/RexWalkControl-v7", "BSR/RexWalkPolicy-v7"]
    registered = set(gym.registry)
    register_all({ids[0]: ENV_SPECS["BSR/RexWalk-v0"]})
    try:
        assert control_twin(ids[0]) == ids[1]
        assert policy_env(ids[0]) == policy_env(ids[1]) == ids[2]
        assert gym.spec(ids[2]).kwargs == {"twin": ids[1]}
        twin = gym.make(ids[1])
        assert twin.unwrapped.spec.id == ids[1] and twin.observation_space == gym.make("BSR/RexWalkControl-v0").observation_space
        twin.close()
        policy = gym.make(ids[2])
        assert policy.unwrapped.twin.spec.id == ids[1]
        policy.close()
        assert control_twin("BSR/RexWalk-v0") == "BSR/RexWalkControl-v0", "v0 is left as it was"
        assert set(gym.registry) - registered == set(ids), "a later one-step env gets no later twins of its own"
    finally:
        for env_id in ids:
            del gym.registry[env_id]
    with pytest.raises(ValueError, match="has no per-step twin"):
        control_twin(ids[0])
    with pytest.raises(ValueError, match="not an env id"):
        control_twin("BSR/Rex Walk")


def test_every_twin_has_a_v1_whose_commands_follow_the_actions_through_the_controllers_lag():
    """BSR/<Env>Control-v1 is v0 with command_tau=0.05 by default (its version history says why);
    v0 is left as it was, and a v1 episode is the v0 episode with that keyword, bit for bit."""
    from bsr_gym.envs import LATER_TWIN_SPECS, is_twin

    from bsr_gym.envs import POLICY_SPECS, policy_env

    twins = {twin.replace("-v0", "-v1") for twin in bsr_gym.CONTROL_SPECS}
    assert set(LATER_TWIN_SPECS) == twins | {policy.replace("-v0", "-v1") for policy in POLICY_SPECS}
    for twin in twins:  # and its policy-search env searches policies for it
        assert LATER_TWIN_SPECS[policy_env(twin)][1] == {"twin": twin}
    for twin, (entry_point, kwargs) in ((t, LATER_TWIN_SPECS[t]) for t in twins):
        v0 = bsr_gym.CONTROL_SPECS[twin.replace("-v1", "-v0")]
        assert is_twin(twin) and entry_point == v0[0] and kwargs == {**v0[1], "command_tau": 0.05}
        assert "command_tau" not in v0[1]
    lagged, by_keyword = gym.make("BSR/RexWalkControl-v1"), gym.make("BSR/RexWalkControl-v0", command_tau=0.05)
    check_env(lagged.unwrapped, skip_render_check=True)
    assert lagged.unwrapped.command_tau == 0.05 and gym.make("BSR/RexWalkControl-v0").unwrapped.command_tau is None
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (30, lagged.action_space.shape[0])).astype(np.float32)
    returns = []
    for env in (lagged, by_keyword):
        env.reset(seed=0)
        returns.append(sum(env.step(a)[1] for a in actions))
        env.close()
    assert returns[0] == returns[1]
