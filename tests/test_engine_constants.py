"""The physical constants each engine really runs with, read back from the simulator's own state
(PyBullet's engine parameters and applied torques, MuJoCo's model, the compiled engine's
arguments), and the step a push lands on. The numbers are written here: a change of time step,
gravity, solver iterations, gains, damping, friction or push timing on any engine is seen."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import bsr_gym  # noqa: F401
from bsr_gym.scenarios import Push
from bsr_gym.sim.pushes import push_schedule

DT = 1 / 240
# Rex's first four joint angles (the hips' theta and psi, the neck's): kp N m/rad, kd N m s/rad, torque N m
REX_KP, REX_KD, REX_TORQUE = [60.0, 49.104, 20.0, 20.0], [0.412, 0.16368, 0.178896, 0.174131], [15.0, 15.0, 5.0, 5.0]


@pytest.mark.parametrize("env_id", ["BSR/RexWalk-v0", "BSR/MrJelloJump-v0", "BSR/A1Walk-v0"])
def test_pybullet_steps_at_240_hz_with_10_solver_iterations_under_earth_gravity(env_id):
    from bsr_gym.engines import pybullet as p

    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    parameters = p.getPhysicsEngineParameters(physicsClientId=env.world.client)
    assert parameters["fixedTimeStep"] == DT and parameters["numSolverIterations"] == 10
    assert (parameters["gravityAccelerationX"], parameters["gravityAccelerationY"],
            parameters["gravityAccelerationZ"]) == (0.0, 0.0, -9.81)
    assert parameters["numSubSteps"] == 0
    env.close()


def test_rexs_pd_torques_on_pybullet_are_the_pinned_gains_as_sent_to_the_engine(monkeypatch):
    from bsr_gym.engines import pybullet as p
    from bsr_gym.sim import articulated

    env = gym.make("BSR/RexWalk-v0").unwrapped
    env.reset(seed=0)
    body, c = env.body, env.world.client
    np.testing.assert_allclose(body.kp[:4], REX_KP, rtol=1e-6)
    np.testing.assert_allclose(body.kd[:4], REX_KD, rtol=1e-5)
    np.testing.assert_array_equal(body.max_torque[:4], REX_TORQUE)
    sent = []

    class Recording:  # PyBullet, with the torques of each TORQUE_CONTROL call kept
        def __getattr__(self, name):
            return getattr(p, name)

        def setJointMotorControlArray(self, body_id, joints, mode, forces, physicsClientId):
            sent.append((mode, forces))
            return p.setJointMotorControlArray(body_id, joints, mode, forces=forces, physicsClientId=physicsClientId)

    monkeypatch.setattr(articulated, "p", Recording())
    q, qd, target = (np.zeros(len(body.joints)) for _ in range(3))
    target[:4] = [0.1, -0.1, 1.0, 0.0]  # errors of 0.1 rad (6 and 4.9 N m) and 1 rad (clipped at 5 N m)
    qd[3] = 2.0  # 2 rad/s against the damping
    body.actuate(target, q, qd)
    (mode, forces), = sent
    assert mode == p.TORQUE_CONTROL
    np.testing.assert_allclose(forces[:4], [6.0, -4.9104, 5.0, -2 * 0.174131], rtol=1e-5)
    for link in body.rod_links[:2]:  # friction 0.8, no joint damping or friction beyond the PD law
        assert p.getDynamicsInfo(body.id, link, physicsClientId=c)[1] == 0.8
        assert p.getJointInfo(body.id, link, physicsClientId=c)[6:8] == (0.0, 0.0)
    env.close()


def test_rexs_mujoco_model_runs_the_same_step_gravity_gains_and_friction():
    pytest.importorskip("mujoco")
    env = gym.make("BSR/RexWalk-v0", backend="mujoco").unwrapped
    env.reset(seed=0)
    model = env.body.model
    assert model.opt.timestep == DT and model.opt.gravity.tolist() == [0.0, 0.0, -9.81]
    assert model.opt.integrator == 0, "explicit Euler, as the PD torques computed for PyBullet are"
    np.testing.assert_allclose(model.actuator_gainprm[:4, 0], REX_KP, rtol=1e-6)
    np.testing.assert_allclose(-model.actuator_biasprm[:4, 1], REX_KP, rtol=1e-6)
    np.testing.assert_allclose(-model.actuator_biasprm[:4, 2], REX_KD, rtol=1e-5)
    np.testing.assert_array_equal(model.actuator_forcerange[:4, 1], REX_TORQUE)
    assert not model.dof_damping.any(), "no joint damping beyond the PD law"
    contacts = model.geom_friction[np.asarray(env.body.contact_geoms)]
    assert (contacts[:, 0] == 0.8).all()
    env.close()


def test_mr_jellos_springs_masses_and_contacts_are_the_same_on_pybullet_and_the_compiled_engine():
    pybullet_env = gym.make("BSR/MrJelloJump-v0").unwrapped
    pybullet_env.reset(seed=0)
    numba_env = gym.make("BSR/MrJelloJump-v0", backend="numba").unwrapped
    numba_env.reset(seed=0)
    body = pybullet_env.body
    assert (body.stiffness == 50.0).all() and (body.damping == 1.0).all() and (body.masses == 0.25).all()
    springs, stiffness, damping, inv_mass, gravity, friction, dt, radius = numba_env.body.constants
    assert len(springs) == 24 and (stiffness == 50.0).all() and (damping == 1.0).all() and (inv_mass == 4.0).all()
    assert (gravity, friction, dt, radius) == (9.81, 0.8, DT, 0.02)
    pybullet_env.close()
    numba_env.close()


def test_a_push_lands_on_the_step_of_its_time_and_a_force_lasts_its_duration():
    done = []

    class Figure:
        def change_velocity(self, dv):
            done.append(("velocity", dv))

        def apply_force(self, force):
            done.append(("force", force))

    schedule = push_schedule(Figure(), [Push(0.5, velocity=(0.3, 0.0, 0.0)),
                                        Push(1.0, force=(0.0, 50.0, 0.0), duration=0.05)], DT)
    assert sorted(schedule) == [120, *range(240, 252)], "0.5 s is before step 120; 0.05 s is 12 steps"
    schedule[120]()
    schedule[251]()
    assert done == [("velocity", (0.3, 0.0, 0.0)), ("force", (0.0, 50.0, 0.0))]
    both = push_schedule(Figure(), [Push(0.5, velocity=(0.1, 0, 0)), Push(0.5, velocity=(0, 0.2, 0))], DT)
    done.clear()
    both[120]()
    assert done == [("velocity", (0.1, 0, 0)), ("velocity", (0, 0.2, 0))], "two pushes at once: both, in order"


def test_a_pushed_rex_changes_velocity_at_the_pushs_step_on_the_raw_state():
    from bsr_gym.engines import pybullet as p

    env = gym.make("BSR/RexWalk-v0").unwrapped
    env.reset(seed=0)
    body = env.body
    motion = body.motion(body.rest, 60, kicks=push_schedule(body, [Push(0.1, velocity=(1.0, 0.0, 0.0))], DT))
    speeds = []
    for _ in range(30):
        motion.advance(body.rest.command)
        speeds.append(p.getBaseVelocity(body.id, physicsClientId=env.world.client)[0][0])
    jumps = np.diff(speeds)
    assert int(np.argmax(jumps)) + 1 == 24 and jumps.max() > 0.5, "kicked just before step 24 (0.1 s), seen after it"
    env.close()


def test_the_pd_damping_is_kp_times_the_damping_time_unless_a_stability_cap_is_lower():
    """kd = min(kp x damping_time, 0.08 I / dt, the parent's cap). With the default 0.05 s every
    joint of Rex is held by a cap; with 1 ms none is, and kd is kp x 1 ms exactly."""
    import dataclasses

    from bsr_gym.characters import load_character
    from bsr_gym.sim.rods import pd_gains

    rex = load_character("rex")
    kp, kd, _ = pd_gains(rex, DT)
    assert (kd < kp * rex.damping_time).all()
    quick = dataclasses.replace(rex, damping_time=0.001)
    kp_quick, kd_quick, _ = pd_gains(quick, DT)
    np.testing.assert_array_equal(kp_quick, kp)
    np.testing.assert_array_equal(kd_quick, kp * 0.001)
