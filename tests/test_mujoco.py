"""backend="mujoco": the same rod figures as PyBullet's, number for number, and the env contract on it."""
import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import bsr_gym  # noqa: F401
from bsr_gym.characters import load_character
from bsr_gym.sim.articulated import ArticulatedBody
from bsr_gym.sim.rods import pd_gains
from bsr_gym.sim.world import PhysicsConfig, World

mujoco = pytest.importorskip("mujoco")
from bsr_gym.sim.mujoco_body import MujocoBody, MujocoWorld  # noqa: E402

FIGURES = ("rex", "cujo", "bob")


@pytest.fixture(scope="module", params=FIGURES)
def bodies(request):
    spec = load_character(request.param)
    world = World(PhysicsConfig())
    yield ArticulatedBody(world, spec), MujocoBody(MujocoWorld(PhysicsConfig()), spec)
    world.close()


def test_the_mjcf_figure_is_the_pybullet_figure(bodies):
    """Masses, rest centre of mass, the place of every contact sphere in any pose (so the joints
    turn about the same axes in the same order) and the PD gains are PyBullet's (positions to 1e-6
    m: PyBullet composes link transforms in single precision, measured 3e-8 m apart)."""
    pybullet_body, mujoco_body = bodies
    spec = pybullet_body.spec
    np.testing.assert_allclose(mujoco_body.masses, pybullet_body.masses, rtol=1e-12)
    assert mujoco_body.start_position == pytest.approx(pybullet_body.start_position, abs=1e-12)
    assert mujoco_body.rest_com_height == pytest.approx(pybullet_body.rest_com_height, abs=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(5):
        limits = spec.angle_limits
        angles = rng.uniform(limits[:, 0], limits[:, 1])
        orientation = tuple(rng.normal(size=4) / 2)
        orientation = tuple(np.array(orientation) / np.linalg.norm(orientation))
        pose = ((0.1, -0.2, 0.7), orientation, angles)
        np.testing.assert_allclose(mujoco_body.contact_positions(*pose), pybullet_body.contact_positions(*pose), atol=1e-6)
        mujoco_body.show_pose(*pose)
        pybullet_body.show_pose(*pose)
        np.testing.assert_allclose(mujoco_body.center_of_mass(), pybullet_body.center_of_mass(), atol=1e-6)
    kp, kd, torque = pd_gains(spec, PhysicsConfig().time_step)
    model = mujoco_body.model
    np.testing.assert_allclose(model.actuator_gainprm[mujoco_body.actuators, 0], kp)
    np.testing.assert_allclose(-model.actuator_biasprm[mujoco_body.actuators, 2], kd)
    np.testing.assert_allclose(model.actuator_forcerange[mujoco_body.actuators, 1], torque)
    np.testing.assert_allclose(pybullet_body.kp, kp)


def test_a_state_survives_the_round_trip_and_the_figure_stands(bodies):
    _, body = bodies
    rng = np.random.default_rng(1)
    n = body.spec.n_angles
    q = rng.normal(size=4)
    state = dataclasses.replace(body.rest, base_orientation=tuple(q / np.linalg.norm(q)), base_linear=(0.3, -0.1, 0.2),
                                base_angular=(0.5, 1.0, -2.0), angles=rng.normal(size=n) * 0.1,
                                rates=rng.normal(size=n), command=rng.normal(size=n))
    body.restore(state)
    back = body.get_state(state.command)
    for field in ("base_position", "base_orientation", "base_linear", "base_angular", "angles", "rates", "command"):
        np.testing.assert_allclose(np.asarray(getattr(back, field)), np.asarray(getattr(state, field)), atol=1e-12)
    still = dataclasses.replace(body.rest, base_linear=(0.0, 0.0, 0.0))
    trajectory = body.simulate(np.zeros((480, n)), still)  # 2 s holding the rest pose
    assert not trajectory.fell and np.abs(trajectory.com[-1] - trajectory.com[0]).max() < 2e-3


@pytest.mark.parametrize("env_id, kwargs", [("BSR/RexWalk-v0", {}), ("BSR/CujoBound-v0", {}), ("BSR/RexTurn-v0", {}),
                                            ("BSR/BobBiped-v0", {}), ("BSR/BobBiped-v0", {"controller": "time"}),
                                            ("BSR/RexWalk-v0", {"controller": "time-symmetric"})])
def test_every_task_and_controller_runs_on_mujoco_with_the_contract(env_id, kwargs):
    """Same action space, same info keys as on PyBullet; deterministic, also after other motions."""
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, backend="mujoco", **kwargs)
    reference = gym.make(env_id, **kwargs)
    assert env.action_space == reference.action_space
    check_env(env.unwrapped, skip_render_check=True)
    rng = np.random.default_rng(2)
    x, other = rng.uniform(-1, 1, (2, *env.action_space.shape))
    env.reset(seed=0)
    reference.reset(seed=0)
    _, fitness, terminated, truncated, info = env.step(x)
    assert terminated and not truncated and np.isfinite(fitness) and not info["diverged"]
    assert set(info) == set(reference.step(x)[4])
    env.step(other)  # a motion that ends elsewhere changes nothing of the next
    again = env.step(x)
    assert again[1] == fitness and np.array_equal(again[4]["com_path"], info["com_path"])
    env.close()
    reference.close()


def test_scenarios_pushes_and_bumps_work_on_mujoco():
    """Pushes act on MuJoCo's figure as on PyBullet's: Rex standing, pushed sideways by a velocity
    change or a force, moves the same way on both engines (measured: the centre of mass 0.479 and
    0.489 m aside after a 2 m/s push, 0.422 and 0.432 m after 200 N for 0.1 s); a start push moves
    him at once; bumps are under his feet from the start."""
    from bsr_gym.scenarios import Ground, Push, Scenario

    envs = {b: gym.make("BSR/RexWalk-v0", backend=b).unwrapped for b in ("pybullet", "mujoco")}
    x = np.zeros(envs["mujoco"].action_space.shape)
    pushes = {"velocity": (Push(time=1.0, velocity=(0.0, -2.0, 0.0)),),
              "force": (Push(time=1.0, force=(0.0, -200.0, 0.0), duration=0.1),)}
    for kind, push in pushes.items():
        moved = {b: env.play(x, Scenario(horizon=2.0, pushes=push)).com[-1, 1] for b, env in envs.items()}
        assert moved["pybullet"] < -0.3 and moved["mujoco"] == pytest.approx(moved["pybullet"], rel=0.1), (kind, moved)
    env = envs["mujoco"]
    still = env.play(x, Scenario(horizon=2.0))
    pushed = env.play(x, Scenario(horizon=2.0, start_speed=0.3, start_direction=90.0))  # 0.3 m/s to the left
    assert pushed.com[1, 1] - still.com[1, 1] > 0.3 * 0.04 * 0.8  # the first sample is 10 steps in
    bumpy = env.play(x, Scenario(horizon=2.0, ground=Ground(bumps=0.3, flat_radius=0.0, coverage=1.0)))
    assert not np.allclose(bumpy.com[:5], still.com[:5])
    for env in envs.values():
        env.close()


def test_a_blown_up_mujoco_motion_gets_the_divergence_penalty(tmp_path, monkeypatch):
    """MuJoCo resets a state that turns non-finite and warns; the motion reports a divergence and the
    env its documented penalty, never NaN; the warning is not written into the working folder
    (MuJoCo's own handler appends to MUJOCO_LOG.TXT there)."""
    monkeypatch.chdir(tmp_path)
    env = gym.make("BSR/RexWalk-v0", backend="mujoco").unwrapped
    rest = env.body.rest
    env.start_state = dataclasses.replace(rest, rates=np.full_like(rest.rates, np.nan))
    fitness, info = env.evaluate(np.zeros(env.action_space.shape))
    assert info["diverged"] and fitness == env.task.diverged_fitness
    fitnesses, _ = env.step_batch(np.zeros((2, *env.action_space.shape)))  # the rollout path sees it too
    assert (fitnesses == env.task.diverged_fitness).all()
    assert list(tmp_path.iterdir()) == []
    env.close()


def test_what_mujoco_does_not_run_says_so():
    with pytest.raises(ValueError, match="unknown backend 'mujoco'; valid: pybullet, numba"):
        gym.make("BSR/MrJelloJump-v0", backend="mujoco")
    with pytest.raises(ValueError, match="unknown backend 'bullet'.*valid: pybullet, mujoco"):
        gym.make("BSR/RexWalk-v0", backend="bullet")
    with pytest.raises(ValueError, match="gui=True is PyBullet's window"):
        gym.make("BSR/RexWalk-v0", backend="mujoco", gui=True)


@pytest.mark.parametrize("name, threads", [("rex-walk", 1), ("bob-biped-time", 2), ("rex-turn", 2), ("cujo-bound", 1),
                                           ("a1-walk", 2)])
def test_a_rollout_batch_is_the_step_loop_bit_for_bit(name, threads):
    """step_batch of time-based controllers on MuJoCo runs in mujoco.rollout's C loop (threads
    included) and gives what step gives for each alone: fitness and every info entry, falls and
    a prelude's start (rex-turn starts where rex-walk left Rex) included; a URDF robot's too (A1
    does not fall under these controllers: the cut is tested on the rod figures)."""
    from bsr_gym import pretrained

    shipped = pretrained.load(name)
    env = shipped.make(backend="mujoco", threads=threads).unwrapped
    rng = np.random.default_rng(3)
    batch = np.vstack([shipped.x, rng.uniform(-1, 1, (5, shipped.x.size)) * 0.5])
    alone = [env.evaluate(x) for x in batch]
    fitnesses, infos = env.step_batch(batch)
    if name != "a1-walk":
        assert not all(info["steps"] == env.n_steps for _, info in alone)  # some fall: the cut is tested
    for (fitness, info), batched, batched_info in zip(alone, fitnesses, infos):
        assert batched == fitness and batched_info.keys() == info.keys()
        for key, value in info.items():
            np.testing.assert_array_equal(batched_info[key], value, err_msg=key)
    env.close()


@pytest.mark.parametrize("name", ["cmaes", "sphc", "sa"])
def test_searches_on_mujoco_are_the_same_whatever_the_workers_and_resume(tmp_path, name):
    """The rollout batches split among worker processes give the serial run, and a run stopped
    at its checkpoint resumes to the same end."""
    from bsr_gym import optimizers

    small = {"sphc": {"initial": 8, "population": 4}}.get(name, {})
    kwargs = dict(budget=32, seed=1, env_kwargs={"backend": "mujoco", "n_steps": 300}, **small)
    serial = optimizers.optimize("BSR/RexWalk-v0", name, workers=1, **kwargs)
    parallel = optimizers.optimize("BSR/RexWalk-v0", name, workers=2, **kwargs)
    np.testing.assert_array_equal(serial.history["fitness"], parallel.history["fitness"])
    first = optimizers.optimize("BSR/RexWalk-v0", name, workers=1, out=tmp_path / "run", checkpoint_every=8,
                                callback=lambda opt, history: len(history) < 16, **kwargs)
    assert len(first.history) < 32
    resumed = optimizers.optimize("BSR/RexWalk-v0", name, workers=1, out=tmp_path / "run", resume=True, **kwargs)
    np.testing.assert_array_equal(resumed.history["fitness"], serial.history["fitness"])


def test_agents_and_neuroevolution_run_on_the_mujoco_twin(tmp_path):
    """SB3 acting per step on the MuJoCo twin (deterministic), and CMA-ES on a linear policy for it."""
    pytest.importorskip("stable_baselines3")
    from bsr_gym import optimizers

    runs = [optimizers.optimize("BSR/RexWalkControl-v0", "ppo", steps=3000, seed=1, n_steps=64, batch_size=32,
                                env_kwargs={"backend": "mujoco", "n_steps": 500}, out=tmp_path / f"run{k}")
            for k in range(2)]
    assert len(runs[0].history) >= 6
    np.testing.assert_array_equal(runs[0].history["fitness"], runs[1].history["fitness"])
    policy = optimizers.optimize("BSR/RexWalkPolicy-v0", "cmaes", budget=8, seed=0, workers=1,
                                 env_kwargs={"policy": "linear", "twin_kwargs": {"backend": "mujoco", "n_steps": 300}})
    assert np.isfinite(policy.best_fitness)


ROBOTS = {"unitree_a1": "a1-walk", "laikago": "laikago-walk", "mini_cheetah": "mini-cheetah-walk"}


@pytest.mark.parametrize("character", ROBOTS)
def test_a_urdf_robot_on_mujoco_is_pybullet_s_robot(character):
    """MuJoCo reads the same URDF: the same links and masses, the same rest pose and start height
    (within 1 cm: PyBullet's bounding boxes carry a collision margin), it stands still (its feet's
    senses carry its weight, not a chatter that swings it), and its motors track the shipped
    walk's commands as PyBullet's do (the joints a mean 0.013-0.029 rad apart over the first 60
    steps, measured; bar 0.035)."""
    from bsr_gym import pretrained

    shipped = pretrained.load(ROBOTS[character])
    envs = {b: shipped.make(backend=b).unwrapped for b in ("pybullet", "mujoco")}
    bodies = {b: env.body for b, env in envs.items()}
    assert bodies["mujoco"].masses.sum() == pytest.approx(bodies["pybullet"].masses.sum(), rel=1e-9)
    assert bodies["mujoco"].start_position[2] == pytest.approx(bodies["pybullet"].start_position[2], abs=0.01)
    np.testing.assert_array_equal(bodies["mujoco"].rest.angles, bodies["pybullet"].rest.angles)
    body, rest = bodies["mujoco"], bodies["mujoco"].rest
    held = body.simulate(np.tile(rest.command, (480, 1)), rest)  # 2 s holding the rest pose
    assert not held.fell and abs(held.com[-1, 2] - held.com[0, 2]) < 0.03
    senses = body.senses()
    senses.reset()
    raw = np.empty(senses.size)
    senses._measure(raw, first=False)  # after standing 2 s: the feet carry the robot's weight
    weight = body.masses.sum() * envs["mujoco"].world.config.gravity
    assert raw[10:10 + senses.n_contacts].sum() == pytest.approx(weight, rel=0.02)
    commands = envs["pybullet"].genome.decode(shipped.x).angle_commands(60, 1 / 240, rest.command)
    angles = {}
    for backend, b in bodies.items():
        motion = b.motion(b.rest, 60)
        angles[backend] = []
        for command in commands:
            motion.advance(command)
            angles[backend].append(motion.read()[0])
    assert np.abs(np.array(angles["mujoco"]) - np.array(angles["pybullet"])).mean() < 0.035
    for env in envs.values():
        env.close()


@pytest.mark.parametrize("kwargs", [{}, {"controller": "sensor"}])
def test_a_urdf_robot_runs_on_mujoco_with_the_contract(kwargs):
    """Every controller kind on a URDF robot on MuJoCo: the same spaces and info keys as on
    PyBullet, deterministic, its twin too."""
    from gymnasium.utils.env_checker import check_env

    env = gym.make("BSR/A1Walk-v0", backend="mujoco", **kwargs)
    reference = gym.make("BSR/A1Walk-v0", **kwargs)
    assert env.action_space == reference.action_space
    check_env(env.unwrapped, skip_render_check=True)
    x = np.random.default_rng(4).uniform(-1, 1, env.action_space.shape)
    env.reset(seed=0)
    reference.reset(seed=0)
    _, fitness, _, _, info = env.step(x)
    assert np.isfinite(fitness) and set(info) == set(reference.step(x)[4])
    assert env.step(x)[1] == fitness
    env.close()
    reference.close()
    twin = gym.make(bsr_gym.control_twin("BSR/A1Walk-v0"), backend="mujoco")
    observation, _ = twin.reset(seed=0)
    assert observation.shape == twin.observation_space.shape
    twin.step(twin.action_space.sample())
    twin.close()


def test_the_compiled_contact_forces_give_numpy_s_bincount_to_the_bit():
    """MujocoSenses sums each contact's 4 pyramid edges and then each sphere's contacts in a
    compiled loop: the same floats as numpy's edge sum and bincount it replaced."""
    from bsr_gym.sim.mujoco_body import _contact_forces

    rng = np.random.default_rng(0)
    for _ in range(200):
        spheres, contacts = int(rng.integers(1, 9)), int(rng.integers(1, 30))
        sphere_of = np.r_[-1, -1, np.arange(spheres)]  # geoms 0 and 1: the ground and a bump
        geom = np.stack([rng.integers(0, 2, contacts), rng.integers(2, 2 + spheres, contacts)], axis=1).astype(np.int32)
        geom[::3] = geom[::3, ::-1]  # either side may be the sphere
        address = (4 * np.arange(contacts)).astype(np.int32)
        address[rng.random(contacts) < 0.2] = -1  # a contact the solver left out
        force = rng.exponential(30.0, 4 * contacts + 4)
        sphere = np.maximum(sphere_of[geom][:, 0], sphere_of[geom][:, 1])
        normal = force[address[:, None] + np.arange(4)].sum(axis=1)
        active = (sphere >= 0) & (address >= 0)
        out = np.empty(spheres)
        _contact_forces(geom, address, force, sphere_of, out)
        np.testing.assert_array_equal(out, np.bincount(sphere[active], weights=normal[active], minlength=spheres))
