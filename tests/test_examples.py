"""The experiment scripts of examples/ that are not run by a docs block: each still plays."""
import importlib.util
from pathlib import Path

import numpy as np

from bsr_gym.scenarios import Scenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_bob_walkers_play_deterministically_and_score():
    """Both foot-placement walkers play a pushed second on Bob's env: finite, repeatable fitness."""
    scenario = [Scenario(horizon=1.0, start_speed=0.25, start_direction=40.0, name="pushed")]
    walker = _module("bob_feedback_walker")
    env = walker._make_env()
    for kind, (_, _, start) in walker.WALKERS.items():
        scores = [walker.fitness(env, start, scenario, True, kind) for _ in range(2)]
        assert np.isfinite(scores[0]) and scores[0] == scores[1], kind
    env.close()
