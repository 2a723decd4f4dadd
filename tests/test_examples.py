"""The experiment scripts of examples/ that are not run by a docs block: each still plays."""
import importlib.util
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from bsr_gym.scenarios import Scenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_bob_walkers_play_deterministically_and_score():
    """Every walker (the two foot-placement laws, the neural one) plays a pushed second on Bob's env:
    finite, repeatable fitness; the neural one, without the lag, is the policy-search env's policy."""
    scenario = [Scenario(horizon=1.0, start_speed=0.25, start_direction=40.0, name="pushed")]
    walker = _module("bob_feedback_walker")
    env = walker._make_env()
    for kind, (_, _, start, _, _) in walker.WALKERS.items():
        scores = [walker.fitness(env, start, scenario, True, kind) for _ in range(2)]
        assert np.isfinite(scores[0]) and scores[0] == scores[1], kind
    for policy in ("linear", "mlp"):
        policy_class, names = walker.WALKERS[policy][:2]
        weights = np.random.default_rng(3).uniform(-0.5, 0.5, len(names))
        trajectory = env.play_policy(policy_class(weights, env.character, lag=False), None)
        searched = gym.make("BSR/BobBipedPolicy-v0", policy=policy)
        searched.reset(seed=0)
        _, reward, *_ = searched.step(weights)
        assert abs(env.task.score(trajectory)[0] - reward) < 1e-3, policy  # the twin scores every second step
        searched.close()
    env.close()


def test_a_walker_lag_is_a_switch_or_a_time_constant():
    """The walkers' command lag: True is the sensor BSR's 50 ms, a number its time constant (an
    eased-lag curriculum's steps), 0 or False none; the 50 ms number plays as True does."""
    walkers = _module("bob_walkers")
    from bsr_gym.controllers.sensor_bsr import COMMAND_TAU

    assert walkers.lag_alpha(False) == walkers.lag_alpha(0.0) == 1.0
    assert walkers.lag_alpha(True) == walkers.lag_alpha(COMMAND_TAU) < walkers.lag_alpha(0.01) < 1.0
    walker = _module("bob_feedback_walker")
    env = walker._make_env()
    scenario = [Scenario(horizon=1.0, start_speed=0.2, name="pushed")]
    scores = {lag: walker.fitness(env, walkers.START, scenario, lag) for lag in (True, COMMAND_TAU, 0.01, False)}
    assert scores[True] == scores[COMMAND_TAU] and len({scores[True], scores[0.01], scores[False]}) == 3
    env.close()


def test_the_imitation_lessons_play_teacher_and_student():
    """examples/bob_imitation.py's DAgger lessons (its tree needs scikit-learn, not installed here):
    the teacher alone, and a one-rule student mixed with it, each label every sense point read."""
    imitation = _module("bob_imitation")
    walkers = _module("bob_walkers")
    from bsr_gym.controllers.sensor_bsr import SensorRule

    env = gym.make("BSR/BobBiped-v0", n_rules=2, horizon=1.0).unwrapped
    scenarios = [Scenario(horizon=1.0, start_speed=0.2, name="pushed")]
    points, labels, lasted = imitation.lessons(env, walkers.START, None, 1.0, scenarios, 0)
    assert len(points) == len(labels) > 0 and points.shape[1] == 34 and labels.shape[1] == 20
    assert np.all(np.abs(labels) <= 1) and 0 < lasted[0] <= 1.0
    rest = tuple(env.start_state.command)
    rules = [SensorRule((-1.0,) * 34, (1.0,) * 34, rest)] * 2
    again = imitation.lessons(env, walkers.START, rules, 0.5, scenarios, 1)
    assert len(again[0]) == len(again[1]) > 0 and np.isfinite(again[2][0])

    class MiddleOfEveryRange:  # a regressor of the senses (--student mlp's place): unit 0 for every angle
        def predict(self, senses):
            assert senses.shape == (1, 34)
            return np.zeros((1, 20))

    lesson = imitation.Lesson(env, walkers.START, None, 0.0, np.random.default_rng(0), MiddleOfEveryRange())
    env.play_policy(lesson, scenarios[0])
    limits = env.character.angle_limits
    assert len(lesson.points) > 0 and np.allclose(lesson.target, limits.mean(axis=1))  # it, not the teacher, acted
    env.close()


def test_the_walker_found_under_the_sensor_lag_walks_through_a_held_out_push():
    """examples/walkers/: the state walkers that `bob_feedback_walker.py --long --ease-lag` found
    (its end, and its checkpoint at 1,728 evaluations) walk a held-out scenario's 20 s under the
    sensor BSR's 50 ms lag, the push mid-walk included, with many alternating forward footfalls."""
    import json

    from bsr_gym.robustness import held_out

    walker = _module("bob_feedback_walker")
    env = walker._make_env()
    scenario = held_out("flat")[0]
    for name in ("bob-state-walker-lag50ms", "bob-state-walker-lag50ms-1728"):
        found = json.loads((EXAMPLES / "walkers" / f"{name}.json").read_text())
        assert found["lag"] == 0.05 and found["kind"] == "state"
        gains = [found["gains"][g] for g in walker.WALKERS["state"][1]]
        trajectory = env.play_policy(walker.walker_of("state", gains, env, found["lag"]), scenario)
        assert not trajectory.fell and trajectory.steps == scenario.n_steps(env.n_steps, 1 / 240), name
        assert env.task.score(trajectory)[1]["forward_steps"] >= 40, name
    env.close()


@pytest.mark.long
def test_the_walker_scripts_refuse_bad_input_in_one_line_and_make_nothing(tmp_path):
    """bob_imitation.py, bob_feedback_walker.py --held-out, robust_gaits.py and robust_agents.py: a missing or broken
    walker.json, an --out that is a file, counts below their least: exit 2, one line naming it, no
    folder made."""
    import subprocess
    import sys

    broken = tmp_path / "broken.json"
    broken.write_text('{"kind": "state", "gains": {}}')
    teacher = str(EXAMPLES / "walkers" / "bob-state-walker-lag50ms.json")
    out = str(tmp_path / "out")
    cases = [("bob_imitation", ["--teacher", str(tmp_path / "missing.json"), "--out", out], "missing.json"),
             ("bob_imitation", ["--teacher", str(broken), "--out", out], "broken.json"),
             ("bob_imitation", ["--teacher", teacher, "--out", str(broken)], "is a file"),
             ("bob_imitation", ["--teacher", teacher, "--out", out, "--rules", "1"], "--rules"),
             ("bob_imitation", ["--teacher", teacher, "--out", out, "--horizon", "nan"], "--horizon"),
             ("bob_feedback_walker", ["--held-out", str(broken)], "broken.json"),
             ("robust_gaits", ["--only", "bob-imitated", "--workers", "0", "--out", out], "--workers"),
             ("robust_gaits", ["--only", "bob-imitated", "--out", str(broken)], "is a file"),
             ("robust_agents", ["--steps", "0", "--out", out], "--steps"),
             ("robust_agents", ["--jobs", "-1", "--out", out], "--jobs"),
             ("robust_agents", ["--out", str(broken)], "is a file")]
    for script, args, named in cases:
        done = subprocess.run([sys.executable, str(EXAMPLES / f"{script}.py"), *args], capture_output=True, text=True)
        assert done.returncode == 2 and named in done.stderr and len(done.stderr.strip().splitlines()) == 1, (script, args,
                                                                                                               done.stderr)
        assert not (tmp_path / "out").exists()


def test_the_robust_agents_arms_differ_only_in_their_pushes(tmp_path):
    """examples/robust_agents.py: both arms' episodes last 10 s from the nominal start's scenario,
    the pushed arm's are drawn from 8 training scenarios (never the held-out seed), and a run
    trains PPO with the study's hyperparameters through the lag on them."""
    from bsr_gym import optimizers
    from bsr_gym.robustness import HELD_OUT_SEED

    module = _module("robust_agents")
    arms = module.arms()
    assert [s["name"] for s in arms["unpushed"]] == ["nominal"] and arms["pushed"][0] == arms["unpushed"][0]
    assert len(arms["pushed"]) == 8 and all(s["pushes"] for s in arms["pushed"][1:])
    assert {s["horizon"] for arm in arms.values() for s in arm} == {10.0}
    assert not any(s["name"].startswith(f"train-{HELD_OUT_SEED}-") for s in arms["pushed"])
    config = optimizers.RunFolder(module.train("pushed", 0, 3000, tmp_path)).config
    assert [s["name"] for s in config["env_kwargs"]["scenarios"]] == [s["name"] for s in arms["pushed"]]
    assert config["env_kwargs"]["command_tau"] == 0.05 and config["env_kwargs"]["task_options"] == {"fall_penalty": 5.0}
    assert config["hyperparameters"]["n_envs"] == 16 and config["hyperparameters"]["learning_rate"] == 3e-5
