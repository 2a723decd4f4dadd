"""Headless rendering on every env."""
import gymnasium as gym
import numpy as np
import pytest

from tests.conftest import ENV_IDS


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rgb_array_and_rgb_array_list(env_id):
    env = gym.make(env_id, render_mode="rgb_array", n_steps=40)
    env.reset(seed=0)
    still = env.render()
    assert still.dtype == np.uint8 and still.ndim == 3 and still.shape[2] == 3
    env.step(env.unwrapped.genome.sample(np.random.default_rng(0)) * 0.2)
    frame = env.render()
    assert frame.shape == still.shape
    listing = gym.make(env_id, render_mode="rgb_array_list", n_steps=40)
    listing.reset(seed=0)
    _, _, _, _, info = listing.step(np.zeros(listing.action_space.shape))
    frames = listing.render()
    assert listing.metadata["render_fps"] == 30
    assert len(frames) == info["steps"] // 8 + 1  # 30 fps at 240 Hz: a frame every 8 steps
    assert all(f.shape == still.shape and f.dtype == np.uint8 for f in frames)
    assert len({f.tobytes() for f in frames}) > 1 or info["steps"] < 8  # the motion is in the frames
