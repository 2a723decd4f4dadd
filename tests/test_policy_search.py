"""Neural policies searched by the suite's optimizers (bsr_gym.envs.policy_search), and the twins
in Gymnasium's and SB3's vector envs."""
from __future__ import annotations


import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bsr_gym
from bsr_gym import optimizers
from bsr_gym.envs import POLICY_SPECS, policy_env
from bsr_gym.envs.policy_search import PolicyGenome, act

from . import cli_process

SHORT = {"twin_kwargs": {"horizon": 0.6}}
CASES = [("BSR/RexWalkPolicy-v0", "linear"), ("BSR/BobBipedPolicy-v0", "mlp"), ("BSR/MrJelloJumpPolicy-v0", "linear")]


def twin_return(twin_id: str, policy_env_unwrapped, x: np.ndarray, **twin_kwargs) -> float:
    """The twin's undiscounted return under the policy ``x``, played by hand."""
    layers, hold = policy_env_unwrapped.genome.decode(x), policy_env_unwrapped.hold
    twin = gym.make(twin_id, **twin_kwargs)
    observation, _ = twin.reset(seed=0)
    total, done = 0.0, False
    while not done:
        observation, reward, terminated, truncated, _ = twin.step(act(layers, hold, observation))
        total, done = total + reward, terminated or truncated
    return total


def test_every_one_step_env_has_a_policy_search_env():
    assert set(POLICY_SPECS) == {e.replace("-v0", "Policy-v0") for e in bsr_gym.ENV_SPECS}
    assert policy_env("BSR/RexWalkControl-v0") == policy_env("BSR/RexWalk-v0") == "BSR/RexWalkPolicy-v0"
    with pytest.raises(ValueError, match="no policy-search env"):
        policy_env("BSR/RexDance-v0")


@pytest.mark.parametrize("env_id, policy", CASES)
def test_a_policy_scores_its_twins_return(env_id, policy):
    env = gym.make(env_id, policy=policy, **SHORT)
    check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=0)
    x = np.random.default_rng(1).uniform(-0.5, 0.5, env.action_space.shape)
    _, fitness, terminated, _, info = env.step(x)
    twin = POLICY_SPECS[env_id][1]["twin"]
    assert terminated and fitness == pytest.approx(twin_return(twin, env.unwrapped, x, horizon=0.6), abs=1e-9)
    assert env.step(x)[1] == fitness  # the same vector, the same motion
    assert info["steps"] > 0


def test_the_zero_policy_holds_the_start_posture_and_the_genome_round_trips():
    env = gym.make("BSR/RexWalkPolicy-v0", policy="mlp", hidden=[8, 4], **SHORT).unwrapped
    assert env.genome.sizes == (env.twin.observation_space.shape[0], 8, 4, env.twin.action_space.shape[0])
    hold_command = env.twin._command(env.hold)
    np.testing.assert_allclose(hold_command, env.twin.motion_env.start_state.command, atol=1e-12)
    layers = env.genome.decode(np.zeros(env.genome.size))
    np.testing.assert_array_equal(act(layers, env.hold, np.ones(env.genome.sizes[0])), np.clip(env.hold, -1, 1))
    x = np.random.default_rng(0).uniform(-1, 1, env.genome.size)
    np.testing.assert_allclose(env.genome.encode(env.genome.decode(x)), x, atol=1e-12)
    assert env.genome.n_rules == 8 + 4 + env.genome.sizes[-1]  # a rule is a unit


@pytest.mark.parametrize("kwargs, says", [({"policy": "transformer"}, "unknown policy"),
                                          ({"policy": "linear", "hidden": [4]}, "no hidden layers"),
                                          ({"twin": "BSR/RexWalk-v0"}, "unknown twin")])
def test_a_policy_env_refuses_what_it_cannot_make(kwargs, says):
    from bsr_gym.envs.policy_search import PolicySearchEnv

    with pytest.raises(ValueError, match=says):
        PolicySearchEnv(**kwargs)
    with pytest.raises(ValueError, match="sizes"):
        PolicyGenome((3,))


@pytest.mark.parametrize("optimizer", ["cmaes", "shc"])
def test_the_suites_searches_optimize_a_policy_the_same_on_any_number_of_workers(optimizer, tmp_path):
    runs = [optimizers.optimize("BSR/RexWalkPolicy-v0", optimizer, budget=12, seed=3, workers=workers,
                                env_kwargs={"policy": "linear", **SHORT}, out=tmp_path / f"w{workers}")
            for workers in (1, 2)]
    assert np.array_equal(runs[0].history["fitness"], runs[1].history["fitness"])
    env = gym.make("BSR/RexWalkPolicy-v0", policy="linear", **SHORT)
    env.reset(seed=0)
    assert env.step(runs[0].best_x)[1] == runs[0].best_fitness


def test_train_with_a_policy_on_the_command_line(tmp_path):
    def run(*args):
        return cli_process.bsr_gym("train", *args, cwd=tmp_path, timeout=300)

    done = run("BSR/RexWalkControl-v0", "--optimizer", "cmaes", "--policy", "linear", "--budget", "4", "--workers", "1",
               "--env-kwarg", "twin_kwargs={'horizon': 0.5}", "--out", "pol", "--no-media", "--quiet")
    assert done.returncode == 0, done.stderr
    assert '"env_id": "BSR/RexWalkPolicy-v0"' in (tmp_path / "pol" / "config.json").read_text()
    for args, says in [(("BSR/RexWalkControl-v0", "--optimizer", "ppo", "--policy", "mlp"), "brings its own"),
                       (("BSR/RexWalkControl-v0", "--optimizer", "cmaes", "--budget", "2"), "--policy linear|mlp")]:
        done = run(*args)
        assert done.returncode == 2 and says in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr


# --- the twins in vector envs -------------------------------------------------------------------------------

def first_returns(vector_env, actions: np.ndarray) -> np.ndarray:
    """Each sub-env's return up to the end of its first episode under ``actions`` (steps, envs, A)."""
    totals, done = np.zeros(actions.shape[1]), np.zeros(actions.shape[1], bool)
    for step_actions in actions:
        _, reward, terminated, truncated, _ = vector_env.step(step_actions)
        totals += np.where(done, 0.0, reward)
        done |= terminated | truncated
        if done.all():
            break
    assert done.all()
    return totals


def sb3_first_returns(vec_env, actions: np.ndarray) -> np.ndarray:
    """:func:`first_returns` for an SB3 VecEnv (it resets a sub-env itself when its episode ends); closes it."""
    vec_env.reset()
    totals, done = np.zeros(actions.shape[1]), np.zeros(actions.shape[1], bool)
    for step_actions in actions:
        _, reward, dones, _ = vec_env.step(step_actions)
        totals += np.where(done, 0.0, reward)
        done |= dones
        if done.all():
            break
    vec_env.close()
    assert done.all()
    return totals


def serial_returns(env_id: str, actions: np.ndarray, **kwargs) -> np.ndarray:
    env = gym.make(env_id, **kwargs)
    out = []
    for k in range(actions.shape[1]):
        env.reset(seed=0)
        total = 0.0
        for step_actions in actions:
            _, reward, terminated, truncated, _ = env.step(step_actions[k])
            total += reward
            if terminated or truncated:
                break
        out.append(total)
    return np.array(out)


@pytest.mark.parametrize("twin", ["BSR/RexWalkControl-v0", "BSR/MrJelloJumpControl-v0"])
def test_twins_in_gymnasium_and_sb3_vector_envs_give_the_serial_returns(twin):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    kwargs = {"horizon": 0.3}
    probe = gym.make(twin, **kwargs)
    steps = probe.unwrapped.n_steps // probe.unwrapped.frame_skip + 2
    hold = probe.unwrapped.hold_action()
    actions = np.clip(hold + np.random.default_rng(0).normal(0, 0.2, (steps, 2, len(hold))), -1, 1).astype(np.float32)
    expected = serial_returns(twin, actions, **kwargs)
    for mode in ("sync", "async"):
        envs = gym.make_vec(twin, num_envs=2, vectorization_mode=mode, **kwargs)
        envs.reset(seed=0)
        np.testing.assert_allclose(first_returns(envs, actions), expected, rtol=0, atol=1e-6)  # float32 rewards
        envs.close()
    # SB3's subprocesses start by forkserver: the id names the module that registers it
    sb3 = make_vec_env(f"bsr_gym:{twin}", n_envs=2, env_kwargs=kwargs, vec_env_cls=SubprocVecEnv)
    np.testing.assert_allclose(sb3_first_returns(sb3, actions), expected, rtol=0, atol=1e-5)


@pytest.mark.parametrize("twin", list(bsr_gym.CONTROL_SPECS))
def test_every_twin_in_a_gymnasium_vector_env_gives_the_serial_returns(twin):
    """Every twin, in-process (the two above also in subprocesses, Gymnasium's and SB3's)."""
    kwargs = {"n_steps": 60}  # 12 control steps
    probe = gym.make(twin, **kwargs)
    steps = probe.unwrapped.n_steps // probe.unwrapped.frame_skip + 2
    hold = probe.unwrapped.hold_action()
    probe.close()
    actions = np.clip(hold + np.random.default_rng(1).normal(0, 0.2, (steps, 2, len(hold))), -1, 1).astype(np.float32)
    expected = serial_returns(twin, actions, **kwargs)
    envs = gym.make_vec(twin, num_envs=2, vectorization_mode="sync", **kwargs)
    envs.reset(seed=0)
    np.testing.assert_allclose(first_returns(envs, actions), expected, rtol=0, atol=1e-6)
    envs.close()
    from stable_baselines3.common.env_util import make_vec_env

    sb3 = make_vec_env(twin, n_envs=2, env_kwargs=kwargs)  # SB3's in-process DummyVecEnv
    np.testing.assert_allclose(sb3_first_returns(sb3, actions), expected, rtol=0, atol=1e-5)
