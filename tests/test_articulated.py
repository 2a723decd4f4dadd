"""Cujo, Rex and Bob: bodies, the time-based BSR controller, tasks, preludes."""
import dataclasses

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest

from bsr_gym.controllers.time_bsr import AngleRule, TimeBSR, TimeBSRGenome
from bsr_gym.envs.articulated import ArticulatedEnv
from bsr_gym.sim.articulated import ArticulatedBody, ArticulatedMotion
from bsr_gym.sim.world import PhysicsConfig, World
from bsr_gym.characters import load_character

BOB = load_character("bob")
CUJO = load_character("cujo")
REX = load_character("rex")

ARTICULATED = ["BSR/CujoBound-v0", "BSR/RexWalk-v0", "BSR/RexTurn-v0", "BSR/BobBiped-v0"]


def test_parameter_counts(capsys):
    counts = {env_id: gym.make(env_id, controller="time").action_space.shape[0] for env_id in ARTICULATED}
    with capsys.disabled():
        print("\ntime-based parameter counts:", counts)
    assert counts["BSR/RexWalk-v0"] == 87  # 2CN - 1, C = 4, N = 11: the paper's figure
    for spec, env_id in ((CUJO, "BSR/CujoBound-v0"), (BOB, "BSR/BobBiped-v0")):
        assert counts[env_id] == 2 * 4 * spec.n_rods - 1
    assert REX.n_rods == BOB.n_rods == 11 and len(REX.contact_points) == 12 and len(BOB.contact_points) == 2


@pytest.mark.parametrize("spec", [CUJO, REX, BOB], ids=lambda s: s.name)
def test_contact_spheres_sit_where_the_spec_puts_them(spec):
    world = World(PhysicsConfig())
    body = ArticulatedBody(world, spec)
    for i, rod in enumerate(spec.rods):
        if len(rod.contacts) != 1:
            continue
        low, high = p.getAABB(body.id, -1 if i == 0 else body.rod_links[i - 1], physicsClientId=world.client)
        expected = np.array(rod.start) + rod.contacts[0] * rod.vector
        np.testing.assert_allclose((np.array(low) + np.array(high)) / 2, expected, atol=1e-6)
    world.close()


def rest_pose_vector(env) -> np.ndarray:
    return env.unwrapped.genome.holding()


@pytest.mark.parametrize("env_id", ["BSR/RexWalk-v0", "BSR/CujoBound-v0"])
def test_quadrupeds_stand_still_with_rest_pose_targets(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    _, _, _, _, info = env.step(rest_pose_vector(env))
    path = info["com_path"]
    drift = np.hypot(*(path[:, :2] - path[0, :2]).T).max()
    assert not info["fell"] and info["steps"] == 1000
    assert drift < 0.02, drift


def test_bob_is_unstable_and_a_fall_ends_the_motion_early():
    env = gym.make("BSR/BobBiped-v0", controller="time")
    env.reset(seed=0)
    _, fitness, _, _, info = env.step(rest_pose_vector(env))  # point feet: he cannot stand
    assert info["fell"] == 1.0 and info["steps"] < 1000
    # the fall costs 1 and forfeits the distance; the time before it earns 1 per second, steps 0.5 each
    expected = -0.5 * abs(np.radians(info["turn_deg"])) - 1.0 + 1.0 * info["seconds"] + 0.5 * info["forward_steps"]
    assert fitness == pytest.approx(expected) and info["seconds"] < 4.0 and info["forward"] > 0.3


def test_bob_fitness_pays_for_alternating_forward_steps():
    """The biped's step count comes from feet sampled in the simulation loop; the metrics, from poses
    recorded every 2 steps, count the same steps on a walking motion."""
    from bsr_gym.sim.articulated import ArticulatedTrajectory
    from bsr_gym.tasks import make_task

    task = make_task("biped_walk")
    times = np.arange(9) * 0.25
    com = np.column_stack([times * 0.4, np.zeros(9), np.full(9, 0.85)])
    left = [(0.0, 0.1, 0.0), (0.15, 0.1, 0.05), (0.3, 0.1, 0.0), (0.3, 0.1, 0.0), (0.3, 0.1, 0.0),
            (0.45, 0.1, 0.05), (0.6, 0.1, 0.0), (0.6, 0.1, 0.0), (0.6, 0.1, 0.0)]
    right = [(0.0, -0.1, 0.0), (0.0, -0.1, 0.0), (0.0, -0.1, 0.0), (0.2, -0.1, 0.05), (0.45, -0.1, 0.0),
             (0.45, -0.1, 0.0), (0.45, -0.1, 0.0), (0.6, -0.1, 0.05), (0.75, -0.1, 0.0)]
    trajectory = ArticulatedTrajectory(times=times, com=com, root_position=com, root_orientation=np.tile([0, 0, 0, 1.0], (9, 1)),
                                       steps=int(times[-1] * 240), fell=False, diverged=False, final=None,
                                       feet=np.stack([np.array(left), np.array(right)], axis=1))
    fitness, info = task.score(trajectory)
    assert info["forward_steps"] == 4  # left, right, left, right
    assert fitness == pytest.approx(info["forward"] + info["seconds"] + 0.5 * 4)
    limp = dataclasses.replace(trajectory, feet=np.stack([np.array(left), np.tile(right[0], (9, 1))], axis=1))
    assert task.score(limp)[1]["forward_steps"] == 1  # one foot stepping twice is one step, not two


def test_bob_swings_a_leg_without_chatter():
    """Lifting and swinging the left leg: the hip follows its target and settles (before the damping
    cap of light parents, his 8 kg pelvis made the hip torque flip +-150 N m every step)."""
    world = World(PhysicsConfig())
    body = ArticulatedBody(world, BOB)
    motion = ArticulatedMotion(body, dataclasses.replace(body.rest, base_linear=(0.0, 0.0, 0.0)), 48)
    hip, knee = BOB.angle_names.index("left_thigh.theta"), BOB.angle_names.index("left_shin.theta")
    target = np.zeros(BOB.n_angles)
    target[hip], target[knee] = -0.5, 0.8
    speeds = []
    for _ in range(48):
        q, qd = motion.read()
        motion.advance(target, q, qd)
        speeds.append(abs(qd[hip]))
    assert abs(q[hip] - target[hip]) < 0.1 and abs(q[knee] - target[knee]) < 0.1, q[[hip, knee]]
    assert max(speeds[-12:]) < 2.0, max(speeds[-12:])  # settled, not chattering at +-20 rad/s
    world.close()


def test_bob_starts_with_a_push_and_topples_without_a_step():
    env = gym.make("BSR/BobBiped-v0", controller="time")
    env.reset(seed=0)
    start = env.unwrapped.start_state
    assert start.base_linear == (0.2, 0.0, 0.0)  # docs/envs.md: a gentle push, 0.2 m/s forward
    _, _, _, _, info = env.step(rest_pose_vector(env))
    assert info["fell"] == 1.0 and info["forward"] > 0.3


def test_task_options_override_the_weights_and_unknown_ones_are_refused():
    env = gym.make("BSR/BobBiped-v0", controller="time", task_options={"step_bonus": 0.0, "alive_bonus": 0.5})
    env.reset(seed=0)
    _, fitness, _, _, info = env.step(rest_pose_vector(env))
    assert "forward_steps" not in info  # no step bonus: the feet are not even tracked
    assert fitness == pytest.approx(-0.5 * abs(np.radians(info["turn_deg"])) - 1.0 + 0.5 * info["seconds"])
    with pytest.raises(ValueError, match="valid names: .*step_bonus"):
        gym.make("BSR/BobBiped-v0", task_options={"step_bonnus": 0.0})


def test_time_bsr_rules_partition_the_period():
    rules = (AngleRule(0.0, (0.0,), 0.1), AngleRule(0.6, (1.0,), 0.1), AngleRule(0.2, (2.0,), 0.1))
    controller = TimeBSR(rules, t_per=1.0)
    np.testing.assert_array_equal(controller.active_rule(np.array([0.0, 0.19, 0.2, 0.59, 0.6, 0.99, 1.1])),
                                  [0, 0, 2, 2, 1, 1, 0])  # repeats with the period


def test_time_genome_layout_decode_and_round_trip(rng):
    genome = TimeBSRGenome(4, REX.angle_limits, t_per=1000 / 240 / 5)
    assert genome.size == 87
    assert [len(genome.indices(rule=r)) for r in range(4)] == [21, 22, 22, 22]
    assert len(genome.indices("time")) == 3 and len(genome.indices("time_constant")) == 4
    for vector in [*rng.uniform(-1, 1, (20, 87)), np.ones(87), -np.ones(87)]:
        controller = genome.decode(vector)
        angles = np.array([r.angles for r in controller.rules])
        assert (angles >= REX.angle_limits[:, 0] - 1e-12).all() and (angles <= REX.angle_limits[:, 1] + 1e-12).all()
        assert all(0.02 - 1e-12 <= r.tau <= 1.0 + 1e-12 for r in controller.rules)
        assert controller.rules[0].t_begin == 0.0
        np.testing.assert_allclose(genome.encode(controller), vector, atol=1e-12)


def test_tau_is_log_uniform_in_the_vector():
    genome = TimeBSRGenome(4, REX.angle_limits, t_per=1.0)
    taus = [genome.decode(v).rules[0].tau for v in np.random.default_rng(0).uniform(-1, 1, (4000, 87))]
    # log-uniform on [0.02, 1]: the geometric midpoint sqrt(0.02) is the median
    assert np.median(taus) == pytest.approx(np.sqrt(0.02), rel=0.08)


def test_prelude_starts_exactly_where_the_prelude_ended(rng):
    walk_env = ArticulatedEnv("rex", "walk")
    walk = rest_pose_vector(walk_env) * 0.5 + rng.uniform(-0.2, 0.2, 87)
    walk_env.evaluate(walk_env.validate(walk))
    end = walk_env.last_trajectory.final
    turn_env = gym.make("BSR/RexTurn-v0", prelude=[walk]).unwrapped
    start = turn_env.start_state
    for field in ("base_position", "base_orientation", "base_linear", "base_angular"):
        assert getattr(start, field) == getattr(end, field), field
    for field in ("angles", "rates", "command"):
        np.testing.assert_array_equal(getattr(start, field), getattr(end, field))
    # the scored segment is measured from there: a rest-pose controller barely moves or turns
    fitness, info = turn_env.evaluate(rest_pose_vector(turn_env))
    assert abs(info["turn_deg"]) < 30 and np.isfinite(fitness)


def test_unknown_names_are_refused():
    with pytest.raises(ValueError, match=r"unknown character 'rover'; shipped: bob, cujo, .*, or the path"):
        ArticulatedEnv("rover", "walk")
    with pytest.raises(ValueError, match=r"'Mr. Jello' is of kind 'mass_spring'; this env takes kind 'articulated' or 'urdf'"):
        ArticulatedEnv("mr_jello", "walk")
    with pytest.raises(ValueError, match=r"unknown controller 'neural'; valid: time, time-symmetric, sensor"):
        ArticulatedEnv("rex", "walk", controller="neural")


@pytest.mark.parametrize("spec", [CUJO, REX, BOB], ids=lambda s: s.name)
def test_the_mirror_swaps_left_and_right_and_flips_roll_and_yaw(spec):
    index, sign = spec.mirror_angles()
    names = spec.angle_names
    np.testing.assert_array_equal(index[index], np.arange(len(names)))  # mirrored twice: itself
    for k, name in enumerate(names):
        twin = names[index[k]]
        assert twin.split(".")[1] == name.split(".")[1]  # theta onto theta, psi onto psi
        if "left" in name:
            assert twin == name.replace("left", "right")
        axis = next(r for r in spec.rods if r.name == name.split(".")[0]).axes[name.endswith("psi")]
        assert sign[k] == (1.0 if axis == "y" else -1.0)


def test_a_symmetric_time_controller_plays_its_half_period_mirrored():
    env = gym.make("BSR/RexWalk-v0", controller="time-symmetric").unwrapped
    assert env.genome.size == 43  # 2 rules of 20 angles and a time constant, 1 boundary: half of 87
    controller = env.genome.decode(np.random.default_rng(3).uniform(-1, 1, 43))
    index, sign = REX.mirror_angles()
    half = controller.t_per / 2
    assert controller.t_per == pytest.approx(1000 / 240 / 5) and len(controller.rules) == 4
    for first, second in zip(controller.rules[:2], controller.rules[2:]):
        assert second.t_begin == pytest.approx(first.t_begin + half) and second.tau == first.tau
        np.testing.assert_array_equal(second.angles, sign * np.array(first.angles)[index])
    assert env.genome.encode(controller) == pytest.approx(env.genome.encode(env.genome.decode(env.genome.encode(controller))))
    # half a period (100 steps) on, the commanded posture is the mirror of now, once the start's
    # transient has decayed (time constants are at most 1 s: after 30 s, by e^-30)
    commands = controller.angle_commands(7400, 1 / 240, np.zeros(20))
    late = commands[7200:7300]
    np.testing.assert_allclose(commands[7300:7400], sign * late[:, index], atol=1e-9)


def test_an_env_builds_its_world_when_first_used_and_plays_the_same():
    """Making an env reads its figure and controller only (bsr-gym list makes every env): the flat
    world is built at the first play, and the motion is the one an env built at once plays."""
    lazy = gym.make("BSR/RexWalk-v0", n_steps=120).unwrapped
    assert lazy._stages == {} and lazy.genome.size == 87
    eager = gym.make("BSR/RexWalk-v0", n_steps=120).unwrapped
    eager.world  # noqa: B018  (built before anything plays)
    x = np.linspace(-1, 1, 87)
    assert lazy.evaluate(x)[0] == eager.evaluate(x)[0]
    assert set(lazy._stages) == set(eager._stages)


@pytest.mark.parametrize("env_id", ["BSR/RexWalk-v0", "BSR/BobBiped-v0"])
def test_the_soles_in_a_pose_are_the_feet_among_all_contact_points_bit_for_bit(env_id):
    """The footfall analysis poses the figure at every recorded pose and reads only the feet's links
    (one call); it gives what posing it and reading every contact point gives."""
    body = gym.make(env_id).unwrapped.body
    rng = np.random.default_rng(0)
    for _ in range(20):
        quaternion = rng.normal(size=4)
        pose = (tuple(rng.normal(0, 1, 3)), tuple(quaternion / np.linalg.norm(quaternion)),
                rng.uniform(-1, 1, len(body.joints)))
        every = body.contact_positions(*pose)[body.spec.foot_indices] - (0.0, 0.0, body.spec.contact_radius)
        assert np.array_equal(body.sole_positions(*pose), every)
