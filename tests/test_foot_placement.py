"""Bob's foot-placement walker (``controller="foot-placement"``): known targets for a known state,
the stance leg's trade on landing, the command lag, the codec, the figures it refuses, and the
mutation a search applies to it."""
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

import bsr_gym  # noqa: F401
from bsr_gym.controllers.foot_placement import GAINS, RANGES, FootPlacement, FootPlacementGenome
from bsr_gym.controllers.sensor_bsr import COMMAND_TAU
from bsr_gym.optimizers.searches.mutation import Mutator, gaussian_mutation, mutation_for

GAIN_VALUES = {"theta0": 0.1, "cd": 0.5, "cv": 0.2, "psi0": 0.05, "cd_side": 0.4, "cv_side": 0.3, "swing_knee": 0.8,
               "swing_time": 0.3, "k_pitch": 1.0, "k_roll": 0.5, "lean": -0.2, "kd_pitch": 0.1}
NAMES = ["torso.theta", "left_thigh.theta", "left_thigh.psi", "left_shin.theta", "right_thigh.theta", "right_thigh.psi",
         "right_shin.theta"]


class Body:
    """A figure whose root and soles are what the test says (what the walker reads of any engine's body)."""

    def __init__(self, position, linear, angular=(0.0, 0.0, 0.0), yaw=0.0, pitch=0.0, feet=((0.0, 0.1, 0.0), (0.0, -0.1, 0.0))):
        from scipy.spatial.transform import Rotation

        orientation = tuple(Rotation.from_euler("ZYX", [yaw, pitch, 0.0]).as_quat())
        self.state = SimpleNamespace(base_position=position, base_orientation=orientation, base_linear=linear,
                                     base_angular=angular)
        self.feet = np.array(feet, float)

    def get_state(self, command):
        return self.state

    def foot_positions(self):
        return self.feet


def walker(**gains):
    return FootPlacement({**GAIN_VALUES, **gains}).policy(NAMES, np.zeros(len(NAMES)), 1 / 240)


def test_the_swing_hip_aims_at_the_offset_and_velocity_and_the_stance_hip_rights_the_pelvis():
    policy = walker()
    # stance is the right foot (index 1) at y = -0.1; the root 0.2 m ahead of it, moving 0.5 m/s forward
    body = Body(position=(0.2, 0.0, 0.9), linear=(0.5, 0.1, 0.0), angular=(0.0, 0.3, 0.0), pitch=0.1)
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.2, -0.05, 0.0])
    t = policy.decide(0, q, body)
    g = GAIN_VALUES
    d, v = np.array([0.2, 0.1]), np.array([0.5, 0.1])  # from the right foot, in the heading's frame (yaw 0)
    k = {name: i for i, name in enumerate(NAMES)}
    assert t[k["left_thigh.theta"]] == pytest.approx(-(g["theta0"] + g["cd"] * d[0] + g["cv"] * v[0]))  # -0.3
    assert t[k["left_thigh.psi"]] == pytest.approx(g["psi0"] + g["cd_side"] * d[1] + g["cv_side"] * v[1])  # 0.12
    assert t[k["left_shin.theta"]] == g["swing_knee"]  # the first half of the swing: folded
    assert t[k["right_shin.theta"]] == 0.05
    pitch = 0.1
    assert t[k["right_thigh.theta"]] == pytest.approx(0.2 + g["k_pitch"] * (pitch - g["lean"]) + g["kd_pitch"] * 0.3)
    assert t[k["right_thigh.psi"]] == pytest.approx(-0.05)  # no roll: the stance hip keeps its angle
    assert t[k["torso.theta"]] == 0.0  # every other joint holds its rest angle


def test_the_targets_are_read_in_the_heading_s_frame_and_kept_to_the_hips_range():
    turned = walker().decide(0, np.zeros(len(NAMES)), Body(position=(0.0, 0.2, 0.9), linear=(0.0, 0.5, 0.0), yaw=np.pi / 2,
                                                            feet=((0.0, 0.0, 0.0), (0.1, 0.0, 0.0))))
    # facing +y, the root 0.2 m ahead of the right foot and 0.1 m to its left, moving forward at 0.5 m/s
    assert turned[1] == pytest.approx(-(0.1 + 0.5 * 0.2 + 0.2 * 0.5))
    assert turned[2] == pytest.approx(0.05 + 0.4 * 0.1)
    far = walker(cd=1.5).decide(0, np.zeros(len(NAMES)), Body(position=(2.0, 0.0, 0.9), linear=(0.0, 0.0, 0.0)))
    assert far[1] == -1.0  # -(0.1 + 3.0), kept to the hip's -1 rad


def test_the_stance_leg_trades_when_the_swing_foot_lands_after_half_a_swing():
    policy = walker(swing_time=0.3)
    lifted = ((0.0, 0.1, 0.05), (0.0, -0.1, 0.0))
    landed = ((0.0, 0.1, 0.0), (0.0, -0.1, 0.0))
    q = np.zeros(len(NAMES))
    policy.decide(0, q, Body((0.0, 0.0, 0.9), (0.0, 0.0, 0.0), feet=landed))
    assert policy.stance == 1  # the left foot on the ground at once: too early to land (phase 0)
    policy.decide(30, q, Body((0.0, 0.0, 0.9), (0.0, 0.0, 0.0), feet=lifted))  # 0.125 s: still swinging
    assert policy.stance == 1
    policy.decide(35, q, Body((0.0, 0.0, 0.9), (0.0, 0.0, 0.0), feet=landed))  # down at 0.146 s, under half of 0.3 s:
    assert policy.stance == 1  # a scuff, not a landing
    policy.decide(40, q, Body((0.0, 0.0, 0.9), (0.0, 0.0, 0.0), feet=landed))  # 0.167 s, past half of 0.3 s, down
    assert (policy.stance, policy.since) == (0, 40)
    right_lifted = ((0.0, 0.1, 0.0), (0.0, -0.1, 0.05))  # the right foot now swings
    policy.decide(100, q, Body((0.0, 0.0, 0.9), (0.0, 0.0, 0.0), feet=right_lifted))  # 0.83 of a swing, in the air
    assert policy.stance == 0
    policy.decide(150, q, Body((0.0, 0.0, 0.9), (0.0, 0.0, 0.0), feet=right_lifted))  # 1.53 swings: the trade is forced
    assert (policy.stance, policy.since) == (1, 150)


def test_it_decides_at_48_hz_and_its_commands_follow_with_the_sensor_controllers_lag():
    policy = walker()
    body = Body((0.2, 0.0, 0.9), (0.5, 0.1, 0.0))
    q = np.zeros(len(NAMES))
    first = policy(0, q, body).copy()
    target = policy.target.copy()
    alpha = 1.0 - np.exp(-(1 / 240) / COMMAND_TAU)
    np.testing.assert_allclose(first, target * alpha)
    moved = Body((1.0, 0.0, 0.9), (0.5, 0.1, 0.0))  # read only at the next decision, 5 physics steps on
    for i in range(1, 5):
        policy(i, q, moved)
    np.testing.assert_array_equal(policy.target, target)
    policy(5, q, moved)
    assert not np.array_equal(policy.target, target)
    np.testing.assert_allclose(policy.command, target * (1 - (1 - alpha) ** 6) + (policy.target - target) * alpha)  # six steps of lag


def test_the_vector_maps_linearly_onto_each_gains_range():
    genome = FootPlacementGenome()
    assert genome.size == 12 and tuple(genome.decode(np.zeros(12)).gains) == GAINS
    low, high = genome.decode(-np.ones(12)).gains, genome.decode(np.ones(12)).gains
    assert all((low[name], high[name]) == RANGES[name] for name in GAINS)
    assert genome.decode(np.full(12, 0.5)).gains["swing_time"] == pytest.approx(0.15 + 0.75 * 0.65)
    x = genome.sample(np.random.default_rng(0))
    np.testing.assert_allclose(genome.encode(genome.decode(x)), x, atol=1e-12)


def test_bob_accepts_it_and_figures_without_his_legs_are_told_what_it_needs():
    env = gym.make("BSR/BobBiped-v0", controller="foot-placement").unwrapped
    assert env.action_space.shape == (12,)
    with pytest.raises(ValueError, match="left_thigh.theta.*Cujo has no"):
        gym.make("BSR/CujoBound-v0", controller="foot-placement")
    with pytest.raises(ValueError, match="Unitree A1 has"):
        gym.make("BSR/A1Walk-v0", controller="foot-placement")
    with pytest.raises(ValueError, match="no rules"):
        gym.make("BSR/BobBiped-v0", controller="foot-placement", n_rules=4)


def test_a_search_creeps_every_gain():
    genome = FootPlacementGenome()
    assert mutation_for(genome) is gaussian_mutation
    child = Mutator(genome, np.random.default_rng(0), creep=0.1)(np.zeros(12))
    assert np.count_nonzero(child) == 12 and np.abs(child).max() < 0.5
