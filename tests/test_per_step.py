"""The per-step control twins: Gymnasium contract, and the same motion and fitness as the one-step envs."""
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bsr_gym
from bsr_gym import optimizers
from bsr_gym.sim.articulated import ArticulatedMotion
from bsr_gym.sim.mass_spring import MassSpringMotion
from bsr_gym.sim.rods import Records
from bsr_gym.tasks import TASKS, make_task

from . import cli_process
from .conftest import ENV_IDS, twin_episode

TWIN_IDS = list(bsr_gym.CONTROL_SPECS)


def test_every_one_step_env_has_a_registered_twin():
    assert TWIN_IDS == [bsr_gym.control_twin(env_id) for env_id in ENV_IDS]
    with pytest.raises(ValueError, match="no per-step twin"):
        bsr_gym.control_twin("BSR/Nobody-v0")


@pytest.mark.parametrize("twin_id", TWIN_IDS)
def test_twins_pass_gymnasium_and_sb3_env_checkers(twin_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(twin_id)
    check_env(env.unwrapped, skip_render_check=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3's checker warns about anything it would not train well on
        sb3_check_env(env.unwrapped)
    # one target per joint angle (10 joints of 2 angles each rod figure, 12 motors each robot) or per
    # spring (Mr. Jello's 24, the worm's 60)
    expected = {"MrJello": 24, "Worm": 60, "A1": 12, "Laikago": 12, "MiniCheetah": 12}
    assert env.action_space.shape == (next((n for k, n in expected.items() if k in twin_id), 20),)
    env.close()


def _one_step_commands(monkeypatch, env_id, x, **kwargs):
    """The one-step env's fitness for ``x`` and the command its motion applied at every physics step."""
    from bsr_gym.sim.mujoco_body import MujocoMotion

    commands = []
    for cls, name in ((ArticulatedMotion, "advance"), (MassSpringMotion, "advance"), (MujocoMotion, "advance")):
        original = getattr(cls, name)

        def logged(self, target, *state, original=original):
            commands.append(np.array(target, float))
            return original(self, target, *state)

        monkeypatch.setattr(cls, name, logged)
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    _, fitness, _, _, info = env.step(x)
    monkeypatch.undo()
    env.close()
    return fitness, info, commands


@pytest.mark.parametrize("env_id, kwargs", [(e, {}) for e in ENV_IDS] + [("BSR/BobBiped-v0", {"controller": "time"})]
                         + [("BSR/RexWalk-v0", {"backend": "mujoco"}), ("BSR/BobBiped-v0", {"backend": "mujoco"})])
def test_playing_a_bsr_controller_through_the_twin_returns_its_fitness(monkeypatch, env_id, kwargs):
    rng = np.random.default_rng(7)
    probe = gym.make(env_id, **kwargs)
    x = rng.uniform(-1, 1, probe.action_space.shape)
    probe.close()
    fitness, info, commands = _one_step_commands(monkeypatch, env_id, x, **kwargs)
    twin = gym.make(bsr_gym.control_twin(env_id), frame_skip=1, normalize_actions=False, **kwargs)
    twin.reset(seed=0)
    episode_return, n = 0.0, 0
    for command in commands:
        _, reward, terminated, truncated, step_info = twin.step(command)
        episode_return += reward
        n += 1
        if terminated or truncated:
            break
    assert n == len(commands)  # the episode ends exactly where the one-step motion ended
    assert terminated == bool(info.get("fell") or info["diverged"]) and truncated != terminated
    assert abs(episode_return - fitness) <= 1e-6 * max(1.0, abs(fitness)), (episode_return, fitness)
    assert step_info["fitness"] == pytest.approx(fitness, abs=1e-12)
    twin.close()


@pytest.mark.parametrize("twin_id, kwargs", [("BSR/RexWalkControl-v0", {}), ("BSR/MrJelloTumbleControl-v0", {}),
                                             ("BSR/RexWalkControl-v0", {"backend": "mujoco"}), ("BSR/RexWalkControl-v1", {}),
                                             ("BSR/MrJelloJumpControl-v1", {})])
def test_a_policy_episode_at_48_hz_is_a_one_step_motion_with_the_same_fitness(twin_id, kwargs):
    """The other direction: random normalized actions at the default rate, replayed by the one-step simulator
    (``one_step_fitness``), with and without the command lag."""
    twin = gym.make(twin_id, **kwargs)
    env = twin.unwrapped
    twin.reset(seed=0)
    twin.action_space.seed(3)
    actions, episode_return, info, _ = twin_episode(twin, lambda: twin.action_space.sample() * 0.5)
    commands = env.physics_commands(actions)
    assert len(commands) == len(actions) * env.frame_skip
    if env._lag is None:  # each action's target, held for frame_skip steps
        np.testing.assert_array_equal(commands[:: env.frame_skip], [env._command(np.asarray(a, float)) for a in actions])
    else:  # every physics step moves the command 1 - exp(-dt / tau) of the way to the target
        first = env._command(np.asarray(actions[0], float))
        start = np.asarray(env._start_command(), float)
        np.testing.assert_allclose(commands[0], start + env._lag * (first - start), rtol=0, atol=1e-15)
    fitness, _ = env.one_step_fitness(actions)
    assert episode_return == pytest.approx(fitness, rel=1e-9, abs=1e-12)
    twin.close()


def test_make_vec_and_episode_end_and_bad_actions():
    envs = gym.make_vec("BSR/RexWalkControl-v0", num_envs=2)
    observations, _ = envs.reset(seed=0)
    assert observations.shape == (2, 54) and observations.dtype == np.float32
    _, rewards, terminated, truncated, _ = envs.step(np.zeros((2, 20), np.float32))
    assert rewards.shape == (2,) and not terminated.any() and not truncated.any()
    envs.close()

    env = gym.make("BSR/MrJelloJumpControl-v0", n_steps=20)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(24,\)"):
        env.step(np.zeros(23))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.full(24, np.nan))
    for _ in range(4):
        _, _, terminated, truncated, _ = env.step(np.zeros(24))
    assert truncated and not terminated  # 20 physics steps = 4 control steps of 5
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(np.zeros(24))
    with pytest.raises(ValueError, match="frame_skip"):
        gym.make("BSR/RexWalkControl-v0", frame_skip=0)


def test_rendering_mid_episode_leaves_the_motion_alone():
    returns, frames = [], []
    for render_mode in (None, "rgb_array"):
        env = gym.make("BSR/CujoBoundControl-v0", render_mode=render_mode, n_steps=200)
        env.reset(seed=0)
        env.action_space.seed(0)
        total = 0.0
        for k in range(40):
            _, reward, terminated, truncated, _ = env.step(env.action_space.sample() * 0.3)
            total += reward
            if render_mode and k % 10 == 0:
                frames.append(env.render())
            if terminated or truncated:
                break
        returns.append(total)
        env.close()
    assert returns[0] == returns[1]
    assert frames[0].shape == (240, 320, 3) and frames[0].dtype == np.uint8 and frames[0].std() > 0


def test_per_step_agents_run_through_the_driver_deterministically(tmp_path):
    runs = [optimizers.optimize("BSR/MrJelloJumpControl-v0", "ppo", steps=670 * 6, seed=1, n_steps=64, batch_size=32,
                                out=tmp_path / f"run{k}") for k in range(2)]
    history = runs[0].history
    assert len(history) == 6 and history["steps"][-1] == 670 * 6  # Mr. Jello's episodes never end early
    np.testing.assert_array_equal(history["fitness"], runs[1].history["fitness"])
    np.testing.assert_array_equal(optimizers.load_history(tmp_path / "run0")["fitness"], history["fitness"])
    assert (tmp_path / "run0" / "policy.zip").is_file() and runs[0].best_x is None
    with pytest.raises(ValueError, match="SB3 agent"):
        optimizers.optimize("BSR/MrJelloJumpControl-v0", "sphc", steps=1000)


def test_one_step_searches_take_a_budget_in_simulation_steps():
    result = optimizers.optimize("BSR/RexWalk-v0", "shc", steps=5000, seed=0, workers=1, env_kwargs={"n_steps": 200})
    steps = result.history["steps"]
    assert steps[-1] >= 5000 and steps[-2] < 5000  # stops with the evaluation that used the budget up
    assert np.all(np.diff(steps) <= 200) and np.all(np.diff(steps) > 0)


KILLED_AGENTS = {  # small settings that still take every path: normalization, gSDE, a replay buffer, noise
    "ppo": {"n_envs": 2, "normalize": True, "use_sde": True, "n_steps": 64, "batch_size": 32},
    "sac": {"n_envs": 2, "use_sde": True, "learning_starts": 150, "train_freq": 8, "gradient_steps": 8, "buffer_size": 3000},
    "td3": {"n_envs": 2, "learning_starts": 150, "train_freq": 4, "gradient_steps": 4, "buffer_size": 3000},
}


@pytest.mark.long
@pytest.mark.parametrize("agent, engine, vec_env", [(agent, "pybullet", "dummy") for agent in sorted(KILLED_AGENTS)]
                         + [("ppo", "mujoco", "subproc")])
def test_a_killed_and_resumed_agent_is_the_run_that_was_not_killed_bit_for_bit(tmp_path, agent, engine, vec_env):
    """SIGKILL at a checkpoint with an episode in flight, resume: the history, the evaluations and
    the final policy are those of the run left alone. Rex falls, so episodes end at different
    steps and the envs are at different points of theirs."""
    import signal
    import time

    import torch

    if engine == "mujoco":
        pytest.importorskip("mujoco")
    twin, steps, settings = "BSR/RexWalkControl-v0", 1500, KILLED_AGENTS[agent]
    run = dict(steps=steps, seed=3, checkpoint_every=6, env_kwargs={"backend": engine}, vec_env=vec_env, **settings)
    whole = optimizers.optimize(twin, agent, out=tmp_path / "whole", **run)
    killed = tmp_path / "killed"
    script = tmp_path / "killed_run.py"
    script.write_text(f"from bsr_gym import optimizers\nif __name__ == '__main__':\n"  # spawned env workers import it
                      f"    optimizers.optimize({twin!r}, {agent!r}, out={str(killed)!r}, **{run!r})\n")
    child = cli_process.start(script=script, cwd=tmp_path)
    checkpoint, deadline = None, time.time() + 240
    while checkpoint is None and time.time() < deadline and child.poll() is None:
        if (killed / "checkpoint.npz").exists():
            child.send_signal(signal.SIGSTOP)  # it writes nothing while we look
            state = optimizers.RunFolder(killed).checkpoint()
            if any(len(env["episode"]["actions"]) for env in state["learner"]["envs"]):
                checkpoint = state  # an episode is in flight: replaying it is what this tests
            else:
                child.send_signal(signal.SIGCONT)
        time.sleep(0.02)
    child.kill()
    child.communicate()
    assert checkpoint is not None, "no checkpoint with an episode in flight before the run ended"
    assert 4 <= len(checkpoint["rows"]) < len(whole.history)
    (killed / "agent-1.zip.tmp").write_bytes(b"half written")  # as a kill mid-write leaves it
    resumed = optimizers.optimize(twin, agent, out=killed, resume=True, **run)
    assert not (killed / "agent-1.zip.tmp").exists()
    for column in ("fitness", "best", "steps"):
        np.testing.assert_array_equal(resumed.history[column], whole.history[column])
    evaluations = [optimizers.RunFolder(folder).evaluations() for folder in (killed, tmp_path / "whole")]
    assert evaluations[0]["return"] == evaluations[1]["return"] and evaluations[0]["steps"] == evaluations[1]["steps"]
    for (name, kept), (_, left_alone) in zip(resumed.controller.policy.state_dict().items(),
                                             whole.controller.policy.state_dict().items()):
        assert torch.equal(kept, left_alone), name
    assert optimizers.load_history(killed)["fitness"].tolist() == whole.history["fitness"].tolist()
    for folder in (killed, tmp_path / "whole"):  # finished: the last checkpoint's agent and buffer are dropped
        assert not [path.name for kind in ("agent", "replay_buffer", "vecnormalize") for path in folder.glob(f"{kind}-*")]


@pytest.mark.long
def test_twins_in_subprocesses_give_the_same_run_and_count_their_cpu(tmp_path):
    """vec_env="subproc" (SB3's SubprocVecEnv): the same history and evaluations as the twins in
    this process, bit for bit, and the cpu column counts the twins' processes too."""
    run = dict(steps=1500, seed=1, n_envs=2, normalize=True, n_steps=64, batch_size=32, checkpoint_every=20)
    here, there = (optimizers.optimize("BSR/RexWalkControl-v0", "ppo", out=tmp_path / kind, vec_env=kind, **run)
                   for kind in ("dummy", "subproc"))
    for column in ("fitness", "best", "steps"):
        np.testing.assert_array_equal(there.history[column], here.history[column])
    evaluations = [optimizers.RunFolder(tmp_path / kind).evaluations()["return"] for kind in ("dummy", "subproc")]
    assert evaluations[0] == evaluations[1] and len(evaluations[0]) >= 2
    assert there.history["cpu"][-1] > 0.5 * here.history["cpu"][-1]  # not just the learner's own process
    with pytest.raises(ValueError, match=r"vec_env must be one of \['dummy', 'subproc'\], got 'ray'"):
        optimizers.optimize("BSR/RexWalkControl-v0", "ppo", steps=300, vec_env="ray")


def test_a_resume_that_cannot_be_is_refused_clearly_and_frees_the_folder(tmp_path):
    run = dict(steps=1500, seed=0, checkpoint_every=2, n_steps=64, batch_size=32)
    optimizers.optimize("BSR/RexWalkControl-v0", "ppo", out=tmp_path / "run", **run)
    folder = optimizers.RunFolder(tmp_path / "run")
    state = folder.checkpoint()
    del state["learner"], state["format"]  # as an older bsr-gym wrote it
    folder.write_checkpoint(state)
    (tmp_path / "run" / "status.json").unlink()  # unfinished, as if killed
    kept = []  # the errors and their tracebacks, kept alive as a REPL keeps the last one
    for _ in range(2):  # the refusal leaves the folder free: the same answer again, not "in use"
        with pytest.raises(ValueError, match="older bsr-gym.*start the run again") as caught:
            optimizers.optimize("BSR/RexWalkControl-v0", "ppo", out=tmp_path / "run", resume=True, **run)
        kept.append(caught)
    (tmp_path / "run" / "status.json").write_text('{"finished": true}')
    for _ in range(2):
        with pytest.raises(ValueError, match="learned its 1500 simulation steps") as caught:
            optimizers.optimize("BSR/RexWalkControl-v0", "ppo", out=tmp_path / "run", resume=True, **run)
        kept.append(caught)


class _Records(Records):
    """An articulated motion's records without a body: a trajectory given a sample at a time."""

    def __init__(self) -> None:
        self.samples, self.feet, self.poses, self.dt = [], [], [], 1 / 240
        self.track_feet, self.fell, self.diverged = True, False, False


def _spinning_walk(n: int = 400, seed: int = 0):
    """Samples of a made-up walk that turns three times round each way (the heading wraps past
    +-pi), wobbles, steps its two feet forward in turn with contact chatter, and falls at the end."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    t = np.arange(n) / n
    yaw = 6 * np.pi * np.sin(2 * np.pi * t) + 0.05 * rng.normal(size=n)
    tilt = 0.2 * rng.normal(size=(n, 2))
    quats = Rotation.from_euler("zyx", np.column_stack([yaw, tilt])).as_quat()
    com = np.cumsum(np.column_stack([0.01 * np.cos(yaw), 0.01 * np.sin(yaw), 0.001 * rng.normal(size=n)]), axis=0)
    feet = np.zeros((n, 2, 3))
    for k in range(n):
        swing = (k // 10) % 2  # each foot swings for 10 samples, then stands
        feet[k, :, :2] = com[k, :2]
        feet[k, swing, 2] = 0.03 * np.sin(np.pi * (k % 10) / 10) + 0.002 * rng.random()
        feet[k, swing, :2] += 0.1 * (k % 10) / 10 * np.array([np.cos(yaw[k]), np.sin(yaw[k])])
    return [(10 * k, com[k], tuple(com[k]), tuple(quats[k])) for k in range(n)], feet


@pytest.mark.parametrize("name", [n for n, entry in TASKS.items() if entry.figure == "articulated"])
def test_an_articulated_tasks_running_score_is_its_score_of_the_motion_so_far_bit_for_bit(name):
    task = make_task(name)
    samples, feet = _spinning_walk()
    records, running = _Records(), task.running()
    assert running is not None  # every articulated task scores a twin's motion a sample at a time
    turns, steps = [], []
    for k, (sample, foot) in enumerate(zip(samples, feet)):
        records.samples.append(sample)
        records.feet.append(foot)
        records.fell = k >= len(samples) - 3
        kept = running.score(records)
        assert kept == task.score(records.trajectory(with_final=False)), k  # the same floats, every term
        turns.append(kept[1]["turn_deg"])
        steps.append(kept[1].get("forward_steps", 0))
    assert max(turns) > 720 and min(turns) < -360  # the heading wrapped past +-pi, both ways
    assert not task.needs_feet or max(steps) >= 4  # and runs of forward footfalls were counted


@pytest.mark.parametrize("twin_id", ["BSR/RexWalkControl-v0", "BSR/BobBipedControl-v0", "BSR/MrJelloJumpControl-v0",
                                     "BSR/MrJelloTumbleControl-v0", "BSR/CujoBoundControl-v0"])
def test_a_twins_reward_is_the_increase_of_its_tasks_score_of_the_motion_so_far(twin_id):
    """The class of the running scores: at every step the twin's fitness is the task's score of the whole motion."""
    env = gym.make(twin_id)
    twin = env.unwrapped
    rng = np.random.default_rng(1)
    for episode, scale in enumerate((0.0, 0.3)):
        env.reset(seed=episode)
        hold, done, total = twin.hold_action(), False, 0.0
        while not done:
            action = np.clip(hold + scale * rng.normal(size=hold.shape), -1, 1).astype(env.action_space.dtype)
            _, reward, terminated, truncated, info = env.step(action)
            total, done = total + reward, terminated or truncated
            if not twin.motion.diverged:
                assert info["fitness"] == twin.task.score(twin._trajectory())[0]
        assert total == pytest.approx(info["fitness"], abs=1e-12)
    env.close()


@pytest.mark.parametrize("agent, options", [("ppo", {"n_steps": 64, "batch_size": 32, "normalize": True}),
                                            ("sac", {"learning_starts": 100, "buffer_size": 2000, "use_sde": True,
                                                     "train_freq": 16})])  # what is tested is not how much it learns
def test_an_agents_policy_is_evaluated_deterministically_at_every_checkpoint_without_touching_its_learning(
        tmp_path, agent, options):
    from bsr_gym.optimizers.agents.twin_episodes import policy_return

    steps = 670 * 6
    runs = {every: optimizers.optimize("BSR/MrJelloJumpControl-v0", agent, steps=steps, seed=4, out=tmp_path / str(every),
                                       checkpoint_every=every, **options) for every in (2, 1000)}
    # evaluating at every second episode (and checkpointing) changes no episode of the learning
    np.testing.assert_array_equal(runs[2].history["fitness"], runs[1000].history["fitness"])
    often, once = (optimizers.RunFolder(tmp_path / str(every)).evaluations() for every in (2, 1000))
    assert often["episodes"] == [2, 4, 6] and once["episodes"] == [6]  # and the final policy
    assert often["steps"] == [670 * 2, 670 * 4, steps] and np.all(np.diff(often["cpu"]) > 0)
    # the last evaluation is the policy the run leaves, as it replays from its files
    assert often["return"][-1] == once["return"][0] == policy_return(tmp_path / "2") == policy_return(tmp_path / "1000")


def test_an_agents_final_policy_replays_to_its_last_evaluation_measured_and_drawn(tmp_path):
    """policy_episode: the final policy acting deterministically on a plain twin (observations through
    its frozen statistics) is its last evaluation's episode to the last bit, on Rex, whose motion a
    last bit changes; drawing it changes nothing, and its motion is measured as a controller's."""
    from bsr_gym.optimizers.agents.twin_episodes import policy_episode

    optimizers.optimize("BSR/RexWalkControl-v0", "ppo", steps=3000, seed=1, out=tmp_path, n_steps=64, batch_size=32,
                        normalize=True, env_kwargs={"command_tau": 0.05})
    last = optimizers.RunFolder(tmp_path).evaluations()["return"][-1]
    seen, drawn = policy_episode(tmp_path), policy_episode(tmp_path, render=True)
    assert seen.episode_return == drawn.episode_return == last and seen.optimizer == "ppo"
    assert not seen.frames and len(drawn.frames) == drawn.metrics["steps"] / 5 + 1 and drawn.fps == 48
    assert seen.metrics["fitness"] == last and {"forward", "foot_slide", "footfalls", "min_up"} <= set(seen.metrics)
