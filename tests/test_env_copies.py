"""Envs pickle and copy as Gymnasium's do (rebuilt from their constructor arguments with a PyBullet
client of their own), and Gymnasium's own generic env tests run over every registered id."""
import copy
import multiprocessing as mp
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import bsr_gym

ALL_IDS = list(bsr_gym.ENV_SPECS) + list(bsr_gym.CONTROL_SPECS)
SHORT = {"n_steps": 60}


def rollout(env, actions, seed=0):
    """Everything the env returns from a reset through these actions (a one-step env steps again
    without a reset; 4 control steps of a twin are far from the end of its 60-step episode)."""
    return [env.reset(seed=seed), *(env.step(action) for action in actions)]


def actions_for(env, n=4, seed=0):
    rng = np.random.default_rng(seed)
    space = env.action_space
    return [rng.uniform(space.low, space.high).astype(space.dtype) for _ in range(n)]


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_determinism_rollout(env_id):
    """Gymnasium's test_env_determinism_rollout: two envs, one seed, the same actions, the same everything."""
    first, second = gym.make(env_id, **SHORT), gym.make(env_id, **SHORT)
    actions = actions_for(first)
    assert data_equivalence(rollout(first, actions), rollout(second, actions), exact=True)
    first.close(), second.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_copies_are_independent_and_outlive_the_original(env_id):
    original = gym.make(env_id, **SHORT)
    actions = actions_for(original)
    expected = rollout(gym.make(env_id, **SHORT), actions)
    original.reset(seed=0)
    original.step(actions[0])  # the original is mid-episode when it is copied
    deep, pickled = copy.deepcopy(original), pickle.loads(pickle.dumps(original))
    for other in (deep, pickled):
        assert other.unwrapped is not original.unwrapped
        client = lambda env: (getattr(env.unwrapped, "motion_env", env.unwrapped)).world.client  # noqa: E731
        assert client(other) != client(original)  # a PyBullet client of its own
    original.step(actions[1])  # stepping the original does not move the copies
    original.close()  # closing the original leaves the copies working
    for other in (deep, pickled):
        assert data_equivalence(rollout(other, actions), expected, exact=True)
        other.close()


def _play_in_this_process(pickled: bytes, actions) -> list:
    env = pickle.loads(pickled)
    return rollout(env, actions)


@pytest.mark.parametrize("env_id", ["BSR/RexWalk-v0", "BSR/MrJelloJumpControl-v0"])
def test_a_pickled_env_runs_in_another_process(env_id):
    env = gym.make(env_id, **SHORT)
    actions = actions_for(env)
    with mp.get_context("spawn").Pool(1) as pool:
        there = pool.apply(_play_in_this_process, (pickle.dumps(env), actions))
    assert data_equivalence(there, rollout(env, actions), exact=True)


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_render_modes(env_id):
    """Gymnasium's test_render_modes: every declared mode makes an env that renders frames."""
    modes = gym.make(env_id).unwrapped.metadata["render_modes"]
    for mode in modes:
        env = gym.make(env_id, render_mode=mode, n_steps=20)
        env.reset(seed=0)
        env.step(env.action_space.sample())
        frames = env.render()
        frames = frames if isinstance(frames, list) else [frames]
        assert frames and all(f.dtype == np.uint8 and f.ndim == 3 and f.shape[2] == 3 for f in frames)
        assert any(f.std() > 0 for f in frames)  # not blank
        env.close()
