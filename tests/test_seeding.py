"""Imitation seeding: a sensor BSR seed made from Bob's walking time-based controller."""
import gymnasium as gym
import numpy as np
import pytest

from bsr_gym import pretrained
from bsr_gym.optimizers.seeding import record_time_motion, seed_from_time

BOB = "BSR/BobBiped-v0"


@pytest.fixture(scope="module")
def teacher():
    return pretrained.load("bob-biped-time")


def test_the_recording_reads_the_senses_of_the_time_based_motion(teacher):
    env = gym.make(BOB)
    time_controller = gym.make(BOB, controller="time").unwrapped.genome.decode(teacher.x)
    recording = record_time_motion(env, time_controller)
    n = len(recording.senses)
    assert n == 1000 // 5 and recording.senses.shape[1] == env.unwrapped.senses.size  # 48 Hz over 1000 steps at 240 Hz
    np.testing.assert_array_equal(recording.commands, time_controller.angle_commands(1000, 1 / 240, np.zeros(20))[::5])
    # the joint-angle senses (the last 20) follow the commands, mapped from the joint limits onto [-1, 1]
    limits = env.unwrapped.character.angle_limits
    commanded = 2 * (recording.commands - limits[:, 0]) / (limits[:, 1] - limits[:, 0]) - 1
    assert np.abs(recording.senses[:, -20:] - commanded).mean() < 0.2
    np.testing.assert_array_equal(recording.rule, time_controller.active_rule(np.arange(n) * 5 / 240))
    assert set(recording.rule) == {0, 1, 2, 3}
    assert np.ptp(recording.senses[:, 0]) > 0.01  # the centre of mass moved: the figure was really played


def test_a_seed_is_deterministic_and_scores_what_it_says(teacher):
    seeds = [seed_from_time(BOB, teacher.x, teacher.env_kwargs, max_evaluations=45) for _ in range(2)]
    seed = seeds[0]
    np.testing.assert_array_equal(seeds[1].x, seed.x)
    assert seed.evaluations == 45 and seed.x.shape == (880,) and np.abs(seed.x).max() <= 1.0
    fitness, info = gym.make(BOB).unwrapped.evaluate(seed.x)
    assert fitness == seed.fitness
    assert info["rules_fired"][0]  # the start rule takes the first posture at once
    assert seed.time_rules == [0, 2, 3, 1]  # Bob's walker's rules in the order they take over
    assert len(seed.describe()) == 4 and seed.as_dict()["x"] == seed.x.tolist()


def test_a_seed_improves_on_imitating_the_postures_alone(teacher):
    """The greedy stimuli must beat the starting point, where every posture rule's box is full."""
    seed = seed_from_time(BOB, teacher.x, teacher.env_kwargs, max_evaluations=140)
    start = seed_from_time(BOB, teacher.x, teacher.env_kwargs, max_evaluations=1)
    assert seed.fitness > start.fitness + 1.0, (seed.fitness, start.fitness)


def test_too_few_sensor_rules_are_refused(teacher):
    with pytest.raises(ValueError, match="needs 5 but the env's controller has 4"):
        seed_from_time(BOB, teacher.x, {"n_rules": 4})


def test_seed_from_the_command_line_then_search_on_from_it(teacher, tmp_path, capsys):
    import json

    from bsr_gym import cli

    out = tmp_path / "seed.json"
    assert cli.main(["seed", BOB, "--from", "bob-biped-time", "--max-evaluations", "5", "--out", str(out), "--quiet"]) == 0
    seed = json.loads(out.read_text())
    assert len(seed["x"]) == 880 and seed["evaluations"] == 5 and "--x0" in capsys.readouterr().out
    run = tmp_path / "run"
    assert cli.main(["train", BOB, "--optimizer", "shc", "--x0", str(out), "--budget", "1", "--workers", "1",
                     "--out", str(run), "--quiet", "--no-media"]) == 0
    assert json.loads((run / "best.json").read_text())["fitness"] == seed["fitness"]  # its one evaluation is the seed
    assert cli.main(["seed", BOB, "--from", "bob-biped", "--out", str(out)]) == 2  # a sensor controller teaches nothing
    assert "controller='sensor'; this run has controller='time'" in capsys.readouterr().err


def test_a_seed_after_sensor_segments_imitates_from_where_they_left_the_figure():
    """A prelude in the keywords is the sensor env's (sensor vectors): the time-based motion is
    recorded from that state, and the time-based env only decodes the teacher."""
    walk, turn = pretrained.load("rex-walk"), pretrained.load("rex-turn")
    first = seed_from_time("BSR/RexWalk-v0", walk.x, {"controller": "sensor"}, max_evaluations=2)
    after = seed_from_time("BSR/RexTurn-v0", turn.x, {"controller": "sensor", "prelude": [first.x]}, max_evaluations=2)
    env = gym.make("BSR/RexTurn-v0", controller="sensor", prelude=[first.x]).unwrapped
    assert env.start_state is not env.body.rest
    assert env.evaluate(after.x)[0] == after.fitness
