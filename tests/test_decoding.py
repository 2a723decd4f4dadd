"""What each controller kind decodes a vector to, and what the decoded controller commands, on
vectors written by hand: known entries, a known rule; a known box, a known choice."""
from __future__ import annotations

import math

import numpy as np
import pytest

from bsr_gym.controllers.mass_spring_bsr import MassSpringGenome
from bsr_gym.controllers.sensor_bsr import SensorBSR, SensorBSRGenome, SensorPolicy, SensorRule
from bsr_gym.controllers.time_bsr import SymmetricTimeBSRGenome, TimeBSRGenome
from bsr_gym.envs.policy_search import PolicyGenome, act

LIMITS = np.array([[-1.0, 1.0], [0.0, 2.0]])  # two joint angles, rad


def test_a_time_controllers_entries_map_onto_begin_times_joint_limits_and_log_time_constants():
    genome = TimeBSRGenome(2, LIMITS, t_per=2.0, tau_range=(0.02, 1.0))
    # rule 0: [angle, angle, tau]; rule 1: [t_begin, angle, angle, tau]
    controller = genome.decode([-1.0, 1.0, -1.0, 0.5, 0.0, 0.5, 1.0])
    first, second = controller.rules
    assert first.t_begin == 0.0 and first.angles == (-1.0, 2.0) and first.tau == pytest.approx(0.02)
    assert second.t_begin == pytest.approx(1.5) and second.angles == (0.0, 1.5) and second.tau == pytest.approx(1.0)
    middle = genome.decode(np.zeros(7)).rules[0].tau
    assert middle == pytest.approx(math.sqrt(0.02 * 1.0)), "the middle of the box is the geometric mean"


def test_the_time_rule_active_at_a_phase_is_the_latest_to_begin_and_the_period_repeats():
    genome = TimeBSRGenome(3, LIMITS, t_per=2.0)
    # rule 1 begins at 1.5 s, rule 2 at 0.5 s: rule 0 holds [0, 0.5), rule 2 [0.5, 1.5), rule 1 [1.5, 2)
    controller = genome.decode([0, 0, 0, 0.5, 0, 0, 0, -0.5, 0, 0, 0])
    times = np.array([0.0, 0.49, 0.5, 1.49, 1.5, 1.99, 2.0, 2.6, 3.7])
    assert controller.active_rule(times).tolist() == [0, 0, 2, 2, 1, 1, 0, 2, 1]


def test_a_time_rules_commands_approach_its_targets_with_its_time_constant():
    genome = TimeBSRGenome(1, LIMITS, t_per=1.0, tau_range=(0.02, 1.0))
    controller = genome.decode([1.0, 1.0, 0.0])  # targets (1, 2) rad, tau = sqrt(0.02) s
    tau, dt = math.sqrt(0.02), 1 / 240
    commands = controller.angle_commands(48, dt, np.zeros(2))
    expected = 1 - np.exp(-np.arange(1, 49) * dt / tau)
    np.testing.assert_allclose(commands, np.outer(expected, [1.0, 2.0]), rtol=1e-9)


def test_a_symmetric_time_controller_plays_its_rules_again_half_a_period_later_mirrored():
    genome = SymmetricTimeBSRGenome(1, LIMITS, t_per=2.0, mirror=(np.array([1, 0]), np.array([1.0, -1.0])))
    controller = genome.decode([-1.0, 0.0, 0.0])  # targets (-1, 1)
    first, mirrored = controller.rules
    assert mirrored.t_begin == 1.0 and mirrored.angles == (1.0, 1.0) and mirrored.tau == first.tau
    assert controller.active_rule(np.array([0.2, 1.2])).tolist() == [0, 1]


def test_a_sensor_rules_box_is_sorted_per_sense_whatever_order_the_vector_gives():
    genome = SensorBSRGenome(1, 3, LIMITS)
    # [a_1..a_3, b_1..b_3, angle, angle]: sense 1 given high-then-low, sense 3 a point
    rule = genome.decode([0.5, -0.2, 0.1, -0.5, 0.4, 0.1, 1.0, -1.0]).rules[0]
    assert rule.low == (-0.5, -0.2, 0.1) and rule.high == (0.5, 0.4, 0.1)
    assert rule.angles == (1.0, 0.0)


class NoSenses:
    """A figure's senses as the sensor policy uses them, without a figure: arbitration reads none."""

    def reset(self) -> None: ...

    def set_period(self, period: float) -> None: ...


def choose(rules: list[tuple[list, list]], point: list) -> int:
    """The rule a sensor policy of these (low, high) boxes picks at ``point`` (-1: none)."""
    controller = SensorBSR(tuple(SensorRule(tuple(lo), tuple(hi), (0.0, 0.0)) for lo, hi in rules))
    return SensorPolicy(controller, NoSenses(), np.zeros(2), 1 / 240, record=False).choose(np.array(point, float))


def test_arbitration_picks_the_smallest_box_holding_the_point_and_none_outside_every_box():
    big, small, elsewhere = ([-1, -1], [1, 1]), ([0.0, 0.0], [0.5, 0.5]), ([0.6, 0.6], [0.9, 0.9])
    assert choose([big, small, elsewhere], [0.2, 0.2]) == 1
    assert choose([big, small, elsewhere], [0.7, 0.7]) == 2
    assert choose([big, small, elsewhere], [-0.5, 0.9]) == 0
    assert choose([small, elsewhere], [-0.5, 0.9]) == -1, "no box: the last targets are kept"
    assert choose([small, small], [0.1, 0.1]) == 0, "equal boxes: the lower index"
    assert choose([big, small], [0.5, 0.5]) == 1, "the bounds are inside"
    assert choose([big], [float("nan"), 0.0]) == -1, "a NaN sense is in no box"


def test_a_mass_spring_rules_entries_map_onto_the_period_and_the_rest_length_range():
    natural = np.array([0.2, 0.3])
    genome = MassSpringGenome(2, natural, rest_range=0.25, t_per=4.0)
    controller = genome.decode([-1.0, -1.0, 1.0, 0.5, 0.0, 0.5])
    first, second = controller.rules
    assert first.t_mid == 0.0 and first.rest_lengths == pytest.approx((0.15, 0.375))
    assert second.t_mid == pytest.approx(3.0) and second.rest_lengths == pytest.approx((0.2, 0.3375))


def test_the_mass_spring_rule_active_is_the_nearest_midpoint_wrapping_only_when_the_script_repeats():
    genome = MassSpringGenome(2, np.array([0.2]), rest_range=0.25, t_per=4.0)
    controller = genome.decode([-0.5, 0.0, 0.25, 0.0])  # midpoints 1 s and 2.5 s
    times = np.array([0.0, 1.7, 1.8, 3.9])
    assert controller.active_rule(times, periodic=False).tolist() == [0, 0, 1, 1]
    assert controller.active_rule(times, periodic=True).tolist() == [0, 0, 1, 0], "3.9 s is 1.1 s from 1 s, around"
    assert controller.intervals() == [(0.0, 1.75), (1.75, 4.0)]


def test_a_neural_policys_weights_are_unit_by_unit_scaled_by_one_over_root_inputs():
    genome = PolicyGenome((4, 2))
    vector = np.arange(10, dtype=float)  # unit 0: w 0..3, b 4; unit 1: w 5..8, b 9
    (weights, bias), = genome.decode(vector)
    np.testing.assert_array_equal(weights, [[0, 0.5, 1, 1.5], [2.5, 3, 3.5, 4]])
    np.testing.assert_array_equal(bias, [4, 9])
    action = act(genome.decode(vector / 40), np.array([0.1, -0.2]), np.array([1.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(action, [0.1 + 0 + 0.1, -0.2 + 5 / 80 + 0.225])
    hidden = PolicyGenome((2, 3, 1))
    assert hidden.size == 3 * 3 + 4 and len(hidden.decode(np.zeros(13))) == 2
