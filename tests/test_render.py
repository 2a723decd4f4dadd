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



@pytest.mark.parametrize("env_id, ground", [("BSR/RexWalk-v0", None), ("BSR/RexWalk-v0", {"bumps": 0.02, "seed": 1}),
                                            ("BSR/MrJelloJump-v0", None)])
def test_the_camera_draws_the_ground_as_tinyrenderer_draws_the_plane(env_id, ground):
    """A camera given the ground fills the pixels where nothing was drawn with the checker its rays
    meet on z = 0; TinyRenderer drawing PyBullet's plane itself gives the same frame but for a few
    pixels on the squares' edges (bsr_gym.render.Camera, benchmarks/bench_render.py)."""
    import pybullet as p

    from bsr_gym.envs.mr_jello import MassSpringEnv
    from bsr_gym.render import Camera
    from bsr_gym.scenarios import Ground

    env = gym.make(env_id, render_mode="rgb_array").unwrapped
    env.reset(seed=0)
    if isinstance(env, MassSpringEnv):
        env.render()
        world = env._painter.world
    else:
        world = env._stage(Ground(**ground) if ground else Ground()).world
    ours, theirs = Camera(world.client, distance=3.0, ground=world.ground), Camera(world.client, distance=3.0)
    for target in ((0.0, 0.0, 0.5), (3.7, -1.2, 0.4)):
        mine = ours.frame(target)
        p.changeVisualShape(world.ground, -1, rgbaColor=[1, 1, 1, 1], physicsClientId=world.client)
        tiny = theirs.frame(target)
        p.changeVisualShape(world.ground, -1, rgbaColor=[1, 1, 1, 0], physicsClientId=world.client)
        differing = (mine != tiny).any(-1)
        assert differing.sum() <= 20, (target, int(differing.sum()))
        assert len(np.unique(tiny.reshape(-1, 3), axis=0)) > 3  # the figure, both squares and the sky are in it
    env.close()
