import gymnasium as gym
import numpy as np
import pytest

import bsr_gym

ENV_IDS = list(bsr_gym.ENV_SPECS)


@pytest.fixture(scope="session")
def jello():
    """One shared Mr. Jello jump env (building PyBullet worlds costs time)."""
    env = gym.make("BSR/MrJelloJump-v0")
    env.reset(seed=0)
    yield env
    env.close()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
