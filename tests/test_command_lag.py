"""The twins' commands that lag their actions (``command_tau``): the BSR controllers' first-order lag."""
import gymnasium as gym
import numpy as np
import pytest

import bsr_gym  # noqa: F401

from .conftest import twin_episode


@pytest.mark.parametrize("twin_id, tau", [("BSR/RexWalkControl-v0", 0.05), ("BSR/MrJelloTumbleControl-v0", 0.1)])
def test_with_command_tau_the_commands_lag_the_actions_and_the_return_is_their_motions_fitness(monkeypatch, twin_id, tau):
    """``command_tau``: each physics step the command moves 1 - exp(-dt / tau) of the way to the
    action's target, from the start posture, as a BSR controller's; the one-step simulator given
    those commands makes the same motion, with the episode's return as its fitness."""
    twin = gym.make(twin_id, command_tau=tau)
    env = twin.unwrapped
    tracked, advance = [], env._advance
    monkeypatch.setattr(env, "_advance", lambda target: tracked.append(target) or advance(target))
    twin.reset(seed=0)
    twin.action_space.seed(5)
    share = -np.expm1(-env.motion_env.physics.time_step / tau)  # 1 - exp(-dt / tau); rounded as the twin does
    # (a walk of random actions is chaotic: a last bit in a command moves its fitness in the first digit)
    actions, episode_return, info, _ = twin_episode(twin, lambda: twin.action_space.sample() * 0.5)
    command, commands = np.array(env._start_command(), float), []
    for action in actions:
        for _ in range(env.frame_skip):
            command = command + share * (env._command(np.asarray(action, float)) - command)
            commands.append(command)
    assert np.abs(np.array(tracked) - commands[: len(tracked)]).max() < 1e-12  # what the joints tracked
    one_step = env.motion_env
    commands = np.array(commands[: info["steps"]])
    start = (one_step.start_state,) if hasattr(one_step, "start_state") else ()
    fitness, _ = one_step.score(one_step.body.simulate(commands, *start))
    assert episode_return == pytest.approx(fitness, rel=1e-9, abs=1e-12)
    twin.close()


def test_the_lag_keeps_random_exploration_from_blowing_rex_up_and_bad_lags_are_refused():
    """Why ``command_tau`` exists: uniform random actions jump Rex's PD targets and his light rods past
    the divergence check; with the sensor BSR's lag (0.05 s) the same actions do not."""
    def diverged(**kwargs) -> int:
        env, rng, count = gym.make("BSR/RexWalkControl-v0", **kwargs), np.random.default_rng(0), 0
        for episode in range(3):
            env.reset(seed=episode)
            while True:
                _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 20).astype(np.float32))
                if terminated or truncated:
                    break
            count += info["diverged"]
        env.close()
        return count

    assert diverged() == 3 and diverged(command_tau=0.05) == 0
    for bad in (0, -0.1, float("nan"), float("inf"), "0.05", True):
        with pytest.raises(ValueError, match="command_tau must be a positive number of seconds"):
            gym.make("BSR/MrJelloJumpControl-v0", command_tau=bad)
