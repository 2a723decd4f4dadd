import gymnasium as gym
import numpy as np
import pytest

import bsr_gym

ENV_IDS = list(bsr_gym.ENV_SPECS)


def pytest_collection_modifyitems(items):
    """The tests marked ``long`` first: pytest-xdist hands tests out in this order, so a long one
    does not start when the other workers are nearly done (and they wait for it)."""
    items.sort(key=lambda item: item.get_closest_marker("long") is None)  # stable: otherwise as collected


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


def evaluate_killing_a_worker(evaluator, batch, after: float):
    """Warm the evaluator's workers, then evaluate ``batch`` while its first worker is killed with
    SIGKILL ``after`` seconds in (mid-batch): (the fitnesses, the killed worker's pid)."""
    import os
    import signal
    import threading

    evaluator(batch[:2])  # workers up and warm
    victim = evaluator.pids()[0]
    killer = threading.Timer(after, os.kill, (victim, signal.SIGKILL))
    killer.start()
    fitness, _ = evaluator(batch)
    killer.join()
    return fitness, victim


def twin_episode(twin, next_action) -> tuple[list[np.ndarray], float, dict, bool]:
    """One episode of ``twin`` from its reset: the actions ``next_action()`` gave, the sum of the
    rewards, the last step's info and whether it was truncated (rather than terminated)."""
    actions, episode_return = [], 0.0
    while True:
        actions.append(np.asarray(next_action()))
        _, reward, terminated, truncated, info = twin.step(actions[-1])
        episode_return += reward
        if terminated or truncated:
            return actions, episode_return, info, truncated
