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


def test_a_gif_holds_every_frame_in_one_palette(tmp_path):
    """write_video's GIF: every frame, at the frame rate, looping, in one palette of the colours of a
    sample of its frames (256 or fewer, as TinyRenderer's motions have): colours far apart come back
    exactly, and a colour the sample missed comes back as the nearest the palette holds."""
    from PIL import Image

    from bsr_gym.render import GIF_PALETTE_FRAMES, write_video

    rng = np.random.default_rng(0)
    colours = rng.integers(0, 256, (40, 3), dtype=np.uint8)
    frames = colours[rng.integers(0, len(colours), (3 * GIF_PALETTE_FRAMES + 1, 12, 16))]
    path = write_video(frames, tmp_path / "m.gif", fps=25)
    with Image.open(path) as gif:
        assert gif.n_frames == len(frames) and gif.info["duration"] == 40 and gif.info["loop"] == 0
        decoded = []
        for k in range(gif.n_frames):
            gif.seek(k)
            decoded.append(np.asarray(gif.convert("RGB")))
    np.testing.assert_array_equal(np.array(decoded), frames)
    odd = frames.copy()
    odd[1, 0, 0] = colours[0].astype(int) + 3  # frame 1 is not in the sample of 16 of 49
    write_video(odd, tmp_path / "odd.gif")
    with Image.open(tmp_path / "odd.gif") as gif:
        gif.seek(1)
        assert tuple(np.asarray(gif.convert("RGB"))[0, 0]) == tuple(colours[0])
