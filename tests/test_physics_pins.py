"""Behaviour pinned to physics and to the paper, with the numbers written here, not read from the
code's own tables: a change to a constant or a rule shows up as what it changes."""
import dataclasses

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest
from scipy.spatial.transform import Rotation

from bsr_gym.sim.articulated import ArticulatedBody, ArticulatedMotion
from bsr_gym.sim.mass_spring import MassSpringBody
from bsr_gym.sim.world import PhysicsConfig, World
from bsr_gym.characters import load_character

MR_JELLO = load_character("mr_jello")
REX = load_character("rex")

G = 9.81


@pytest.mark.parametrize("tilt_deg, fallen", [(50, False), (55, False), (59, False), (61, True), (65, True), (80, True)])
def test_a_figure_tilted_past_60_degrees_has_fallen(tilt_deg, fallen):
    """docs/envs.md: a fall is the root's up axis more than 60 degrees from vertical."""
    world = World(PhysicsConfig(gravity=0.0))  # nothing moves him: the tilt he starts with is the tilt checked
    body = ArticulatedBody(world, REX)
    orientation = tuple(Rotation.from_euler("x", tilt_deg, degrees=True).as_quat())
    start = dataclasses.replace(body.rest, base_position=(0.0, 0.0, 1.0), base_orientation=orientation)
    motion = ArticulatedMotion(body, start, 10)
    for _ in range(10):
        q, qd = motion.read()
        motion.advance(np.zeros(20), q, qd)
    assert motion.fell is fallen
    world.close()


def test_the_sense_filter_has_a_time_constant_of_50_ms():
    """docs/envs.md: every sense passes a first-order low-pass filter with a 0.05 s time constant.
    A joint angle that jumps is read at 48 Hz; after t the sense has come 1 - exp(-t / 0.05) of the way."""
    env = gym.make("BSR/BobBiped-v0").unwrapped
    senses = env.senses
    period = 1 / 48
    senses.reset()
    senses.set_period(period)
    rest = np.zeros(20)
    k = senses.names.index("angle.left_thigh.theta")
    start = senses.read(rest)[k]
    step = rest.copy()
    step[k - (senses.size - 20)] = 0.3  # rad, well inside the thigh's limits (-1.0, 0.6)
    target = (0.3 - (-1.0 + 0.6) / 2) * 2 / (0.6 + 1.0)  # the limits mapped onto [-1, 1]
    readings = [senses.read(step)[k] for _ in range(12)]
    for n, value in enumerate(readings, 1):
        expected = target + (start - target) * np.exp(-n * period / 0.05)
        assert value == pytest.approx(expected, abs=1e-9), n
    env.close()


@pytest.mark.parametrize("mu", [0.4, 0.8, 1.0, 1.6, 5.0])
def test_friction_decides_how_far_a_sliding_mass_goes(mu):
    """Coulomb friction: a point mass sliding at v0 stops after v0^2 / (2 mu g)."""
    world = World(PhysicsConfig())
    spec = dataclasses.replace(MR_JELLO, friction=mu)
    body = MassSpringBody(world, spec)
    mass, v0 = body.ids[0], 2.0
    for other in body.ids[1:]:
        p.resetBasePositionAndOrientation(other, (50.0, 50.0, 0.02), (0, 0, 0, 1), physicsClientId=world.client)
    start = np.array(p.getBasePositionAndOrientation(mass, physicsClientId=world.client)[0])
    p.resetBaseVelocity(mass, (v0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=world.client)
    for _ in range(600):  # 2.5 s: longer than the slowest stop here (mu = 0.4: 0.51 s)
        p.stepSimulation(physicsClientId=world.client)
    travelled = p.getBasePositionAndOrientation(mass, physicsClientId=world.client)[0][0] - start[0]
    # to within 3 %, or one time step of travel at the start speed for the shortest slides
    assert travelled == pytest.approx(v0 ** 2 / (2 * mu * G), rel=0.03, abs=v0 / 240)
    world.close()


def test_mr_jellos_friction_is_the_documented_0_8():
    """docs/envs.md: Coulomb friction 0.8 for Mr. Jello's masses (the constant behind his shipped motions)."""
    world = World(PhysicsConfig())
    body = MassSpringBody(world, MR_JELLO)
    mass, v0 = body.ids[0], 1.5
    for other in body.ids[1:]:
        p.resetBasePositionAndOrientation(other, (50.0, 50.0, 0.02), (0, 0, 0, 1), physicsClientId=world.client)
    start = p.getBasePositionAndOrientation(mass, physicsClientId=world.client)[0][0]
    p.resetBaseVelocity(mass, (v0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=world.client)
    for _ in range(480):
        p.stepSimulation(physicsClientId=world.client)
    travelled = p.getBasePositionAndOrientation(mass, physicsClientId=world.client)[0][0] - start
    assert travelled == pytest.approx(v0 ** 2 / (2 * 0.8 * G), rel=0.03)
    world.close()


@pytest.mark.parametrize("speed, diverged", [(60.0, False), (100.0, True)])
def test_a_joint_at_pybullets_velocity_clamp_is_a_diverged_simulation(speed, diverged):
    """docs/envs.md: a joint faster than 95 rad/s means the simulation has diverged: no limb of these
    figures turns that fast, and PyBullet clamps joints at 100 rad/s (its maxJointVelocity), so a
    limit above that could never fire. Rex's tail is set spinning just before the 10-step check."""
    world = World(PhysicsConfig(gravity=0.0))
    body = ArticulatedBody(world, REX)
    joint = body.joints[REX.angle_names.index("tail.theta")]

    def spin() -> None:
        p.resetJointState(body.id, joint, p.getJointState(body.id, joint, physicsClientId=world.client)[0], speed,
                          physicsClientId=world.client)

    start = dataclasses.replace(body.rest, base_position=(0.0, 0.0, 1.0))
    motion = ArticulatedMotion(body, start, 20, kicks={8: spin})
    for _ in range(20):
        q, qd = motion.read()
        if motion.advance(np.zeros(20), q, qd):
            break
    assert motion.diverged is diverged and (motion.steps == 10) is diverged
    world.close()
