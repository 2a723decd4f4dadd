"""The sensor-affine controller: the paper's sensor rule when its gains are zero (bit for bit, a
whole motion), a known response for a known box, gain and sense; its layout, codec and mutations."""
import gymnasium as gym
import numpy as np
import pytest

import bsr_gym  # noqa: F401
from bsr_gym.controllers.genome import ParamKind
from bsr_gym.controllers.sensor_affine import GAIN_SCALE, SensorAffineBSR, SensorAffineGenome, SensorAffineRule
from bsr_gym.optimizers.searches.mutation import Mutator, relevance_rule


def test_with_zero_gains_a_motion_is_the_sensor_controllers_bit_for_bit():
    paper = gym.make("BSR/BobBiped-v0", record_senses=True).unwrapped
    affine = gym.make("BSR/BobBiped-v0", controller="sensor-affine", record_senses=True).unwrapped
    assert affine.action_space.shape == (10 * (2 * 34 + 20 + 20 * 34),)  # 7,680
    for seed in range(3):
        x = paper.genome.sample(np.random.default_rng(seed))
        x[: 2 * 34] = np.where(np.arange(68) < 34, -1.0, 1.0)  # rule 0 holds every sense point: it fires
        y = affine.genome.from_paper(x)
        (_, fitness, *_, info), (_, same, *_, same_info) = paper.step(x), affine.step(y)
        assert fitness == same and info["rules_fired"].tolist() == same_info["rules_fired"].tolist()
        np.testing.assert_array_equal(info["com_path"], same_info["com_path"])
        np.testing.assert_array_equal(info["senses"], same_info["senses"])
    assert info["rules_fired"][0]


def test_a_rule_answers_with_its_posture_moved_by_its_gains_about_the_boxs_centre():
    class Senses:  # two senses, read as given
        def reset(self):
            pass

        def set_period(self, period):
            pass

        def read(self, angles):
            return np.array([0.5, -0.2])

    rule = SensorAffineRule(low=(0.0, -0.6), high=(0.6, 0.2), angles=(0.1, -0.3), gains=((1.0, 0.0), (0.5, -2.0)))
    policy = SensorAffineBSR((rule,), limits=((-1.0, 1.0), (-0.4, 0.4))).policy(Senses(), np.zeros(2), 1 / 240)
    policy(0, lambda: np.zeros(2))
    # s - centre = (0.5 - 0.3, -0.2 + 0.2) = (0.2, 0.0): targets 0.1 + 0.2 and -0.3 + 0.1, the second kept to its -0.4 limit
    np.testing.assert_allclose(policy.target, [0.3, -0.2])
    far = SensorAffineRule(low=(0.0, -0.6), high=(0.6, 0.2), angles=(0.1, -0.3), gains=((0.0, 0.0), (-5.0, 0.0)))
    policy = SensorAffineBSR((far,), limits=((-1.0, 1.0), (-0.4, 0.4))).policy(Senses(), np.zeros(2), 1 / 240)
    policy(0, lambda: np.zeros(2))
    assert policy.target.tolist() == [0.1, -0.4]  # -0.3 - 1.0, kept to the joint's limit


def test_the_layout_codec_and_the_gain_scale():
    genome = SensorAffineGenome(3, 4, np.array([[-1.0, 1.0], [-0.5, 0.5]]))
    per_rule = 2 * 4 + 2 + 2 * 4
    assert genome.size == 3 * per_rule and len(genome.indices(ParamKind.GAIN, rule=1)) == 8
    x = genome.sample(np.random.default_rng(0))
    controller = genome.decode(x)
    again = genome.decode(genome.encode(controller))  # (a vector's two bounds come back sorted, as the paper's genome gives them)
    for rule, same in zip(controller.rules, again.rules):
        assert (same.low, same.high) == (rule.low, rule.high)
        np.testing.assert_allclose(np.array(same.gains), np.array(rule.gains), atol=1e-12)
        np.testing.assert_allclose(same.angles, rule.angles, atol=1e-12)
    x[genome.indices(ParamKind.GAIN, rule=0)] = np.linspace(-1, 1, 8)
    assert genome.decode(x).rules[0].gains[0][0] == -GAIN_SCALE and genome.decode(x).rules[0].gains[1][3] == GAIN_SCALE
    assert genome.decode(genome.from_paper(np.zeros(3 * 10))).rules[2].gains == ((0.0,) * 4,) * 2
    with pytest.raises(ValueError, match="gain matrix of 2 joints x 4 senses"):
        genome.encode(SensorAffineBSR(tuple(SensorAffineRule(r.low, r.high, r.angles, ((0.0,),)) for r in controller.rules)))


def test_a_new_rule_of_the_relevance_heuristic_starts_as_the_papers_rule_and_a_creep_moves_gains():
    genome = SensorAffineGenome(4, 3, np.array([[-1.0, 1.0]]))
    x = genome.sample(np.random.default_rng(1))
    path = np.random.default_rng(2).uniform(-0.5, 0.5, (20, 3))
    rule = relevance_rule(x, genome, np.random.default_rng(3), {"senses": path, "rules_fired": np.array([True, False, True, True])})
    assert rule == 1 and not x[genome.indices(ParamKind.GAIN, rule=1)].any()  # zero gains: the paper's constant rule
    assert np.abs(x[genome.indices(ParamKind.GAIN, rule=0)]).min() > 0  # the others keep theirs
    mutator = Mutator(genome, np.random.default_rng(4))
    assert mutator.needs_infos and mutator.enrich_rounds == 4  # as the sensor genome: the driver records senses
    children = [mutator(x, {"senses": path}) for _ in range(20)]
    assert any(np.any(c[genome.indices(ParamKind.GAIN)] != x[genome.indices(ParamKind.GAIN)]) for c in children)


def test_every_articulated_env_takes_it_and_refuses_a_period():
    for env_id in ("BSR/RexWalk-v0", "BSR/CujoBound-v0", "BSR/A1Walk-v0"):
        env = gym.make(env_id, controller="sensor-affine").unwrapped
        _, fitness, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
        assert np.isfinite(fitness) and isinstance(env.genome, SensorAffineGenome)
    with pytest.raises(ValueError, match="the sensor controllers have no period"):
        gym.make("BSR/RexWalk-v0", controller="sensor-affine", t_per=1.0)
