"""Mr. Jello's controller, genome and physics."""
import numpy as np
import pybullet as p
import pytest

from bsr_gym.controllers.mass_spring_bsr import MassSpringBSR, MassSpringGenome, SpringRule
from bsr_gym.sim.mass_spring import MassSpringBody
from bsr_gym.sim.world import PhysicsConfig, World
from bsr_gym.characters import load_character

MR_JELLO = load_character("mr_jello")


@pytest.fixture(scope="module")
def genome():
    return MassSpringGenome(10, MR_JELLO.natural_lengths, MR_JELLO.rest_range, t_per=670 / 240)


@pytest.fixture(scope="module")
def body():
    world = World(PhysicsConfig())
    yield MassSpringBody(world, MR_JELLO)
    world.close()


def test_lattice_is_the_papers_cube():
    kinds = np.array(MR_JELLO.spring_kinds)
    assert len(MR_JELLO.nodes) == 8 and MR_JELLO.n_springs == 24
    assert (kinds == "edge").sum() == 12 and (kinds == "cross").sum() == 12
    lengths = MR_JELLO.natural_lengths
    np.testing.assert_allclose(lengths[kinds == "edge"], 0.5)
    np.testing.assert_allclose(lengths[kinds == "cross"], 0.5 * np.sqrt(2))


def test_genome_layout(genome):
    assert genome.size == 250 and genome.n_rules == 10
    assert genome.rule_slice(3) == slice(75, 100)
    np.testing.assert_array_equal(genome.indices("time"), np.arange(0, 250, 25))
    assert len(genome.indices("rest_length", rule=2)) == 24


def test_every_point_decodes_to_a_valid_controller(genome, rng):
    vectors = np.vstack([rng.uniform(-1, 1, (50, 250)), np.ones(250), -np.ones(250)])
    low, high = MR_JELLO.natural_lengths * (1 - MR_JELLO.rest_range), MR_JELLO.natural_lengths * (1 + MR_JELLO.rest_range)
    for vector in vectors:
        controller = genome.decode(vector)
        mids = np.array([r.t_mid for r in controller.rules])
        assert ((0 <= mids) & (mids <= genome.t_per)).all()
        rest = np.array([r.rest_lengths for r in controller.rules])
        assert (rest >= low - 1e-12).all() and (rest <= high + 1e-12).all()
        spans = sorted(controller.intervals())
        assert spans[0][0] == 0.0 and spans[-1][1] == genome.t_per
        assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))  # a partition of [0, t_per)


def test_encode_decode_round_trip(genome, rng):
    vector = rng.uniform(-1, 1, 250)
    np.testing.assert_allclose(genome.encode(genome.decode(vector)), vector, atol=1e-12)
    controller = genome.decode(vector)
    again = genome.decode(genome.encode(controller))
    np.testing.assert_allclose([r.rest_lengths for r in again.rules], [r.rest_lengths for r in controller.rules])
    with pytest.raises(ValueError, match="expected 10 rules"):
        genome.encode(MassSpringBSR(controller.rules[:3], genome.t_per))


def test_active_rule_is_nearest_midpoint_and_lag_is_first_order():
    natural = np.ones(2)
    controller = MassSpringBSR((SpringRule(0.75, (2.0, 2.0)), SpringRule(0.25, (0.5, 0.5))), t_per=1.0)
    dt, tau = 0.01, 0.05
    commands = controller.rest_length_commands(100, dt, natural, tau)
    np.testing.assert_array_equal(controller.active_rule(np.array([0.0, 0.49, 0.51, 0.99]), False), [1, 1, 0, 0])
    alpha = 1 - np.exp(-dt / tau)
    assert commands[0, 0] == pytest.approx(1 + alpha * (0.5 - 1))  # one lag step toward rule 1
    assert commands[49, 0] == pytest.approx(0.5, abs=1e-4)  # settled on rule 1's target
    assert commands[99, 0] == pytest.approx(2.0, abs=1e-4)  # then on rule 0's
    # periodic: with t_per shorter than the episode the script repeats
    # periodic: the script repeats and phase distance wraps around the period
    periodic = MassSpringBSR((SpringRule(0.1, (1.0, 1.0)), SpringRule(0.3, (1.0, 1.0))), t_per=0.5)
    np.testing.assert_array_equal(periodic.active_rule(np.array([0.25, 0.6, 0.48]), True), [1, 0, 0])
    np.testing.assert_array_equal(periodic.active_rule(np.array([0.48]), False), [1])


def test_natural_lengths_leave_him_at_rest(body):
    commands = np.tile(MR_JELLO.natural_lengths, (670, 1))
    com = body.simulate(commands).com
    drift = np.hypot(*(com[:, :2] - com[0, :2]).T).max()
    assert drift < 1e-3
    settled = body.simulate(commands).positions
    np.testing.assert_allclose(settled[-1], settled[-2], atol=1e-4)  # at rest once settled


def test_com_falls_as_g_predicts(body):
    """Internal spring forces must cancel: the whole cube, dropped, falls like one mass."""
    start = body.start.copy()
    body.start = start + [0.0, 0.0, 3.0]
    try:
        com = body.simulate(np.tile(MR_JELLO.natural_lengths, (120, 1))).com
    finally:
        body.start = start
    t = 120 / 240
    assert com[0, 2] - com[-1, 2] == pytest.approx(0.5 * 9.81 * t**2, rel=0.01)


def test_a_mass_slides_with_coulomb_friction(body):
    """Spheres must slide, not roll: a pushed mass decelerates at mu g."""
    world = body.world
    speed, steps = 2.0, 60
    sphere = body.ids[0]
    body.reset()
    for other in body.ids[1:]:  # park the others far away
        p.resetBasePositionAndOrientation(other, (50.0 + other, 0, 0.02), (0, 0, 0, 1), physicsClientId=world.client)
    p.resetBaseVelocity(sphere, (speed, 0, 0), (0, 0, 0), physicsClientId=world.client)
    for _ in range(steps):
        p.stepSimulation(physicsClientId=world.client)
    v = p.getBaseVelocity(sphere, physicsClientId=world.client)[0][0]
    deceleration = (speed - v) / (steps / 240)
    assert deceleration == pytest.approx(MR_JELLO.friction * 9.81, rel=0.03)
    body.reset()
