"""Bob's sensor-walker study: the walkers play deterministically and score, the DAgger lessons
label what they read, the shipped state walkers walk a held-out push, and the scripts refuse bad
input in one line.

pytest puts this folder first on ``sys.path`` (its default import mode), so the study's modules
import here as they do when a script of the folder runs.
"""
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import bob_feedback_walker
import bob_imitation
import bob_walkers
from bsr_gym.scenarios import Push, Scenario

HERE = Path(__file__).resolve().parent


def test_the_bob_walkers_play_deterministically_and_score():
    """Every walker (the two foot-placement laws, the neural one) plays a pushed second on Bob's env:
    finite, repeatable fitness; the neural one, without the lag, is the policy-search env's policy."""
    scenario = [Scenario(horizon=1.0, start_speed=0.25, start_direction=40.0, name="pushed")]
    env = bob_feedback_walker._make_env()
    for kind, (_, _, start, _, _) in bob_feedback_walker.WALKERS.items():
        scores = [bob_feedback_walker.fitness(env, start, scenario, True, kind) for _ in range(2)]
        assert np.isfinite(scores[0]) and scores[0] == scores[1], kind
    for policy in ("linear", "mlp"):
        policy_class, names = bob_feedback_walker.WALKERS[policy][:2]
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
    from bsr_gym.controllers.sensor_bsr import COMMAND_TAU

    assert bob_walkers.lag_alpha(False) == bob_walkers.lag_alpha(0.0) == 1.0
    assert bob_walkers.lag_alpha(True) == bob_walkers.lag_alpha(COMMAND_TAU) < bob_walkers.lag_alpha(0.01) < 1.0
    env = bob_feedback_walker._make_env()
    scenario = [Scenario(horizon=1.0, start_speed=0.2, name="pushed")]
    scores = {lag: bob_feedback_walker.fitness(env, bob_walkers.START, scenario, lag) for lag in (True, COMMAND_TAU, 0.01, False)}
    assert scores[True] == scores[COMMAND_TAU] and len({scores[True], scores[0.01], scores[False]}) == 3
    env.close()


def test_the_imitation_lessons_play_teacher_and_student():
    """studies/bob_sensor_walker/bob_imitation.py's DAgger lessons (its tree needs scikit-learn, not installed here):
    the teacher alone, and a one-rule student mixed with it, each label every sense point read."""
    from bsr_gym.controllers.sensor_bsr import SensorRule

    env = gym.make("BSR/BobBiped-v0", n_rules=2, horizon=1.0).unwrapped
    scenarios = [Scenario(horizon=1.0, start_speed=0.2, name="pushed")]
    points, labels, lasted = bob_imitation.lessons(env, bob_walkers.START, None, 1.0, scenarios, 0)
    assert len(points) == len(labels) > 0 and points.shape[1] == 34 and labels.shape[1] == 20
    assert np.all(np.abs(labels) <= 1) and 0 < lasted[0] <= 1.0
    rest = tuple(env.start_state.command)
    rules = [SensorRule((-1.0,) * 34, (1.0,) * 34, rest)] * 2
    again = bob_imitation.lessons(env, bob_walkers.START, rules, 0.5, scenarios, 1)
    assert len(again[0]) == len(again[1]) > 0 and np.isfinite(again[2][0])

    class MiddleOfEveryRange:  # a regressor of the senses (--student mlp's place): unit 0 for every angle
        def predict(self, senses):
            assert senses.shape == (1, 34)
            return np.zeros((1, 20))

    lesson = bob_imitation.Lesson(env, bob_walkers.START, None, 0.0, np.random.default_rng(0), MiddleOfEveryRange())
    env.play_policy(lesson, scenarios[0])
    limits = env.character.angle_limits
    assert len(lesson.points) > 0 and np.allclose(lesson.target, limits.mean(axis=1))  # it, not the teacher, acted
    env.close()


def test_the_walker_found_under_the_sensor_lag_walks_through_a_held_out_push():
    """studies/bob_sensor_walker/walkers/: the state walkers that `bob_feedback_walker.py --long --ease-lag` found
    (its end, and its checkpoint at 1,728 evaluations) walk a held-out scenario's 20 s under the
    sensor BSR's 50 ms lag, the push mid-walk included, with many alternating forward footfalls."""
    from bsr_gym.robustness import held_out

    env = bob_feedback_walker._make_env()
    scenario = held_out("flat")[0]
    for name in ("bob-state-walker-lag50ms", "bob-state-walker-lag50ms-1728"):
        found = json.loads((HERE / "walkers" / f"{name}.json").read_text())
        assert found["lag"] == 0.05 and found["kind"] == "state"
        gains = [found["gains"][g] for g in bob_feedback_walker.WALKERS["state"][1]]
        trajectory = env.play_policy(bob_feedback_walker.walker_of("state", gains, env, found["lag"]), scenario)
        assert not trajectory.fell and trajectory.steps == scenario.n_steps(env.n_steps, 1 / 240), name
        assert env.task.score(trajectory)[1]["forward_steps"] >= 40, name
    env.close()


def test_the_package_s_foot_placement_kind_is_the_state_walker_and_ships_the_1728_checkpoint():
    """``controller="foot-placement"`` (bsr_gym.controllers.foot_placement) plays the study's state
    walker under the 50 ms lag bit for bit, through a start push and a push mid-walk; the shipped
    reference walker's vector decodes to the 1,728-evaluation checkpoint's gains."""
    from bsr_gym import pretrained
    from bsr_gym.controllers.foot_placement import FootPlacement

    found = json.loads((HERE / "walkers" / "bob-state-walker-lag50ms-1728.json").read_text())
    gains = [found["gains"][g] for g in bob_walkers.GAINS]
    scenario = Scenario(horizon=3.0, start_speed=0.25, start_direction=40.0, name="pushed",
                        pushes=(Push(time=1.5, velocity=(0.1, -0.2, 0.0)),))
    study = bob_feedback_walker._make_env()
    package = gym.make("BSR/BobBiped-v0", controller="foot-placement").unwrapped
    walker = FootPlacement(dict(zip(bob_walkers.GAINS, gains))).policy(package.character.angle_names,
                                                                       package.start_state.command, 1 / 240)
    theirs = study.play_policy(bob_walkers.FootPlacement(gains, study.character, lag=True), scenario)
    ours = package.play_policy(walker, scenario)
    assert ours.steps == theirs.steps == 720 and not ours.fell
    np.testing.assert_array_equal(ours.com, theirs.com)
    shipped = pretrained.load(bob_feedback_walker.SHIPPED_AS)
    assert shipped.env_kwargs["controller"] == "foot-placement" and shipped.bars == "robust"
    np.testing.assert_allclose(list(package.genome.decode(shipped.x).gains.values()), gains, rtol=0, atol=1e-15)
    study.close()
    package.close()


@pytest.mark.long
def test_the_walker_scripts_refuse_bad_input_in_one_line_and_make_nothing(tmp_path, refuses):
    """bob_imitation.py and bob_feedback_walker.py --held-out: a missing or broken walker.json, an
    --out that is a file, counts below their least."""
    broken = tmp_path / "broken.json"
    broken.write_text('{"kind": "state", "gains": {}}')
    teacher = str(HERE / "walkers" / "bob-state-walker-lag50ms.json")
    out = str(tmp_path / "out")
    refuses(HERE / "bob_imitation.py", ["--teacher", str(tmp_path / "missing.json"), "--out", out], "missing.json")
    refuses(HERE / "bob_imitation.py", ["--teacher", str(broken), "--out", out], "broken.json")
    refuses(HERE / "bob_imitation.py", ["--teacher", teacher, "--out", str(broken)], "is a file")
    refuses(HERE / "bob_imitation.py", ["--teacher", teacher, "--out", out, "--rules", "1"], "--rules")
    refuses(HERE / "bob_imitation.py", ["--teacher", teacher, "--out", out, "--horizon", "nan"], "--horizon")
    refuses(HERE / "bob_feedback_walker.py", ["--held-out", str(broken)], "broken.json")
    refuses(HERE / "bob_feedback_walker.py", ["--ship", str(broken)], "broken.json")
    unlagged = tmp_path / "unlagged.json"
    unlagged.write_text(json.dumps({**json.loads(Path(teacher).read_text()), "lag": False}))
    refuses(HERE / "bob_feedback_walker.py", ["--ship", str(unlagged)], "50 ms lag")
    assert not (tmp_path / "out").exists()


def test_an_affine_student_recovers_a_teacher_that_is_affine_in_each_box():
    """Two boxes (a tree's one split on the first sense), and in each a teacher whose targets are a
    posture plus gains times the senses about the box's centre: the least-squares fit gives back
    exactly those, and the sensor-affine policy answers a sense point with the teacher's target."""
    from types import SimpleNamespace

    from bsr_gym.controllers.genome import to_unit

    rng = np.random.default_rng(0)
    limits = np.array([[-1.0, 1.0], [-0.5, 0.8]])
    points = rng.uniform(-1, 1, (400, 3))
    split = 0.2
    right = points[:, 0] > split
    # a fitted tree as scikit-learn lays it out (node 0 splits; 1, 2 are leaves), without scikit-learn
    tree = SimpleNamespace(tree_=SimpleNamespace(children_left=[1, -1, -1], children_right=[2, -1, -1], feature=[0, 0, 0],
                                                 threshold=[split, 0.0, 0.0], value=np.zeros((3, 2, 1))),
                           apply=lambda x: np.where(x[:, 0] <= split, 1, 2))
    boxes = {False: ((-1 + split) / 2, (-0.2, 0.4), [[-0.1, 0.0, 0.04], [0.05, 0.0, 0.0]]),  # centre's s0, posture, gains
             True: ((split + 1) / 2, (0.3, -0.1), [[0.1, -0.05, 0.0], [0.0, 0.08, 0.02]])}
    teacher = np.array([np.add(boxes[r][1], np.array(boxes[r][2]) @ (s - [boxes[r][0], 0.0, 0.0]))
                        for r, s in zip(right, points)])
    labels = to_unit(teacher, limits[:, 0], limits[:, 1])
    rules = bob_imitation.affine_rules(tree, points, labels, limits, ridge=0.0)
    assert len(rules) == 2
    for rule in rules:
        _, posture, gains = boxes[rule.low[0] > -1]  # the right box starts at the split
        np.testing.assert_allclose(rule.angles, posture, atol=1e-9)
        np.testing.assert_allclose(rule.gains, gains, atol=1e-9)

    class Senses:
        size = 3

        def reset(self):
            pass

        def set_period(self, period):
            pass

    policy = bob_imitation.controller_of(rules, limits).policy(Senses(), np.zeros(2), 1 / 240)
    for k in range(5):
        np.testing.assert_allclose(policy.respond(policy.choose(points[k]), points[k]), teacher[k], atol=1e-9)
