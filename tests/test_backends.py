"""The mass-spring envs' numba backend: agreement with PyBullet, batches, and the env contract.

Tolerances are set from benchmarks/backend_agreement.py (docs/backends.md): over 200 random and
200 searched controllers per task, the largest fitness difference measured was 3e-8 (m) and the
largest centre-of-mass distance between the two paths 1e-7 m; the tests allow 10x that.
"""
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bsr_gym  # noqa: F401
from bsr_gym import optimizers
from bsr_gym.characters import load_character
from bsr_gym.metrics import motion_report
from bsr_gym.pretrained import load
from bsr_gym.sim.mass_spring import Kinematics, MassSpringBody
from bsr_gym.sim.kabsch_numba import CompiledKinematics
from bsr_gym.sim.mass_spring_numba import CONTACT_ERP, CONTACT_SLOP, CONTACT_THRESHOLD, NumbaMassSpring
from bsr_gym.sim.world import PhysicsConfig, World

ROOT = Path(__file__).resolve().parents[1]
FITNESS_TOLERANCE = 3e-7  # m, 10x the largest difference measured
PATH_TOLERANCE = 1e-6  # m, 10x the largest centre-of-mass distance measured
SHIPPED = {"jello-jump": "BSR/MrJelloJump-v0", "jello-tumble": "BSR/MrJelloTumble-v0",
           "jello-shuffle": "BSR/MrJelloShuffle-v0", "worm-crawl": "BSR/WormCrawl-v0"}


@pytest.fixture(scope="module")
def jump():
    pybullet, numba = gym.make("BSR/MrJelloJump-v0").unwrapped, gym.make("BSR/MrJelloJump-v0", backend="numba").unwrapped
    yield pybullet, numba
    pybullet.close()
    numba.close()


@pytest.mark.parametrize("name", list(SHIPPED))
def test_shipped_controllers_score_and_pass_on_numba(name):
    shipped = load(name)
    report = motion_report(SHIPPED[name], shipped.x, {"backend": "numba"})
    assert report.fitness == pytest.approx(shipped.fitness, abs=FITNESS_TOLERANCE)
    assert report.passed, report.lines()


@pytest.mark.parametrize("env_id", ["BSR/MrJelloJump-v0", "BSR/MrJelloTumble-v0", "BSR/MrJelloShuffle-v0"])
def test_random_controllers_follow_the_same_path_on_both_backends(env_id):
    pybullet, numba = gym.make(env_id).unwrapped, gym.make(env_id, backend="numba").unwrapped
    vectors = np.random.default_rng(11).uniform(-1, 1, (12, pybullet.genome.size))
    fitness, _ = numba.step_batch(vectors)
    for x, f in zip(vectors, fitness):
        expected, _ = pybullet.evaluate(x)
        reference = pybullet.last_trajectory.com
        numba.evaluate(x)
        assert f == pytest.approx(expected, abs=FITNESS_TOLERANCE)
        assert np.abs(numba.last_trajectory.com - reference).max() < PATH_TOLERANCE


def test_contact_and_friction_match_pybullet_step_by_step():
    """The model's pieces, one mass at a time: landing, resting in the ground, sliding and sticking,
    pushed down and pushed sideways, against PyBullet over every step (not only the end)."""
    spec = load_character("mr_jello")
    world = World(PhysicsConfig())
    body, engine = MassSpringBody(world, spec), NumbaMassSpring(spec)
    rng = np.random.default_rng(5)
    for _ in range(4):  # random strongly varying rest lengths: hops, slides and stops on all 8 masses
        commands = spec.natural_lengths * rng.uniform(0.6, 1.4, (60, 24)).repeat(8, axis=0)[:400]
        a, b = body.simulate(commands).positions, engine.simulate(commands).positions
        assert np.abs(a - b).max() < PATH_TOLERANCE
    world.close()


def test_batches_change_no_result(jump):
    """A controller's result does not depend on the batch it is in, its place there, or the batch size."""
    _, numba = jump
    vectors = np.random.default_rng(2).uniform(-1, 1, (9, numba.genome.size))
    alone = [numba.step(x)[1] for x in vectors]
    together, infos = numba.step_batch(vectors)
    shuffled, _ = numba.step_batch(vectors[::-1])
    np.testing.assert_array_equal(together, alone)
    np.testing.assert_array_equal(shuffled[::-1], alone)
    assert infos[3]["com_path"].shape == numba.step(vectors[3])[4]["com_path"].shape


def test_commands_computed_in_the_loop_equal_the_controllers_own(jump):
    """`_play` computes the rest lengths inside the compiled loop; fed the controller's own command
    array instead (`simulate`), the motion is the same bit for bit, periodic or not."""
    _, numba = jump
    rng = np.random.default_rng(3)
    for kwargs in ({}, {"t_per": 0.5}, {"n_steps": 1500, "n_rules": 3}):
        env = gym.make("BSR/MrJelloJump-v0", backend="numba", **kwargs).unwrapped
        vectors = rng.uniform(-1, 1, (4, env.genome.size))
        played = env.body.play_batch(env.genome, vectors, env.n_steps)
        for x, trajectory in zip(vectors, played):
            commands = env.genome.decode(x).rest_length_commands(env.n_steps, env.physics.time_step,
                                                                 env.spec_data.natural_lengths, env.spec_data.actuation_tau)
            np.testing.assert_array_equal(env.body.simulate(commands).positions, trajectory.positions)


def test_compiled_kinematics_equal_numpys():
    rng = np.random.default_rng(4)
    reference = load_character("mr_jello").nodes
    frames = reference + rng.normal(0, 0.05, (300, 8, 3))  # near-rigid frames, and
    frames[::7] = rng.normal(0, 1, (len(frames[::7]), 8, 3))  # scrambled ones (reflections)
    frames[::11, :, 2] = 0.0  # and flat ones
    rotations = Kinematics.rotations(frames, reference)
    np.testing.assert_allclose(CompiledKinematics.rotations(frames, reference), rotations, atol=1e-12)
    np.testing.assert_allclose(CompiledKinematics.rotation_steps(rotations), Kinematics.rotation_steps(rotations),
                               atol=1e-12)


def test_compiled_twin_senses_equal_numpys_and_stay_finite():
    """Mr. Jello's twin reads its senses compiled every control step; the numpy form is the reference."""
    senses = gym.make("BSR/MrJelloJumpControl-v0").unwrapped.senses
    rng = np.random.default_rng(5)
    for k in range(200):  # near-rigid bodies up in the air, on and in the ground, squashed flat, scrambled
        positions = senses.reference + rng.normal(0, 0.02 * (1 + k % 4), (8, 3)) + [0, 0, rng.uniform(-0.3, 1.0)]
        if k % 9 == 0:
            positions[:, 2] = 0.01
        if k % 13 == 0:
            positions = rng.normal(0, 1, (8, 3))
        previous = positions + rng.normal(0, 0.01 * (1 + k % 3), (8, 3))
        np.testing.assert_allclose(senses.read(positions, previous), senses.read_reference(positions, previous),
                                   atol=1e-12)
    broken = senses.reference.copy()
    broken[0, 0], broken[1, 2] = np.nan, np.inf
    read = senses.read(broken, senses.reference)
    assert read.shape == (senses.size,) and np.all(np.isfinite(read)) and np.all(np.abs(read) <= 1)


def test_divergence_stops_at_the_same_step_with_the_penalty():
    stiff = {"edge_stiffness": 1e7, "cross_stiffness": 1e7}
    action = np.random.default_rng(0).uniform(-1, 1, 250)
    results = []
    for backend in ("pybullet", "numba"):
        env = gym.make("BSR/MrJelloJump-v0", backend=backend, **stiff)
        env.reset()
        _, reward, terminated, _, info = env.step(action)
        assert info["diverged"] is True and reward == -1.0 and terminated
        assert np.isfinite(env.step(np.zeros(250))[1])  # still usable
        results.append(info["steps"])
    assert results[0] == results[1] < 670
    fitness, infos = gym.make("BSR/MrJelloJump-v0", backend="numba", **stiff).unwrapped.step_batch(
        np.stack([action, action]))
    assert list(fitness) == [-1.0, -1.0] and all(i["diverged"] for i in infos)


def test_numba_envs_pass_the_env_checker_and_render(jump):
    pybullet, _ = jump
    for env_id in ("BSR/MrJelloJump-v0", "BSR/WormCrawl-v0", "BSR/MrJelloJumpControl-v0"):
        env = gym.make(env_id, backend="numba")
        check_env(env.unwrapped, skip_render_check=True)
        env.close()
    x = load("jello-jump").x
    frames = []
    for backend in ("pybullet", "numba"):
        env = gym.make("BSR/MrJelloJump-v0", backend=backend, render_mode="rgb_array_list")
        env.reset()
        env.step(x)
        frames.append(np.array(env.render()))
        env.close()
    assert frames[0].shape == frames[1].shape and frames[0].std() > 0
    assert np.mean(frames[0] != frames[1]) < 0.01  # paths 1e-8 m apart: the same pixels, or nearly


def test_per_step_twin_on_numba_returns_the_one_step_fitness():
    """The twin drives a NumbaMotion a step at a time; its return is the one-step fitness of the
    same commands on the same backend, and agrees with PyBullet's twin."""
    returns = []
    for backend in ("pybullet", "numba"):
        twin = gym.make("BSR/MrJelloJumpControl-v0", backend=backend)
        twin.reset(seed=0)
        rng, total, done = np.random.default_rng(1), 0.0, False
        while not done:
            _, reward, terminated, truncated, info = twin.step(rng.uniform(-1, 1, 24))
            total += reward
            done = terminated or truncated
        assert total == pytest.approx(info["fitness"], abs=1e-9)
        returns.append(total)
        twin.close()
    assert returns[1] == pytest.approx(returns[0], abs=FITNESS_TOLERANCE)


def test_searches_on_numba_are_deterministic_across_workers_and_resume(tmp_path):
    kwargs = {"backend": "numba"}
    serial = optimizers.optimize("BSR/MrJelloJump-v0", "cmaes", budget=60, seed=3, workers=1, env_kwargs=kwargs)
    parallel = optimizers.optimize("BSR/MrJelloJump-v0", "cmaes", budget=60, seed=3, workers=2, env_kwargs=kwargs,
                                   out=tmp_path / "run")
    np.testing.assert_array_equal(serial.history["fitness"], parallel.history["fitness"])
    stopped = optimizers.optimize("BSR/MrJelloJump-v0", "cmaes", budget=60, seed=3, workers=1, env_kwargs=kwargs,
                                  out=tmp_path / "stopped", checkpoint_every=10,
                                  callback=lambda opt, history: len(history) < 30)
    assert len(stopped.history) < 60
    resumed = optimizers.optimize("BSR/MrJelloJump-v0", "cmaes", budget=60, seed=3, workers=1, env_kwargs=kwargs,
                                  out=tmp_path / "stopped", resume=True)
    np.testing.assert_array_equal(resumed.history["fitness"], serial.history["fitness"])


def test_every_optimizer_runs_on_numba():
    for name in optimizers.available():
        hp = {"sphc": {"initial": 12, "population": 4}, "sphc-random": {"population": 4}}.get(name, {})
        result = optimizers.optimize("BSR/MrJelloShuffle-v0", name, budget=16, seed=1, workers=1,
                                     env_kwargs={"backend": "numba"}, **hp)
        assert np.isfinite(result.best_fitness) and len(result.history) == 16


def test_bad_backend_input_is_refused_clearly(jump):
    _, numba = jump
    with pytest.raises(ValueError, match="unknown backend 'bullet'; valid: pybullet, numba"):
        gym.make("BSR/MrJelloJump-v0", backend="bullet")
    with pytest.raises(ValueError, match="needs backend='pybullet'"):
        gym.make("BSR/MrJelloJump-v0", backend="numba", gui=True)
    with pytest.raises(ValueError, match=r"shape \(C, 250\)"):
        numba.step_batch(np.zeros(250))
    with pytest.raises(ValueError, match=r"shape \(C, 250\)"):
        numba.step_batch([])
    bad = np.zeros((3, 250))
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match=r"1 non-finite entries: \[4\]=nan"):
        numba.step_batch(bad)
    cli = subprocess.run([sys.executable, "-m", "bsr_gym.cli", "train", "BSR/MrJelloJump-v0", "--budget", "4",
                          "--env-kwarg", "backend=bullet"], capture_output=True, text=True)
    assert cli.returncode == 2 and len(cli.stderr.strip().splitlines()) == 1 and "unknown backend" in cli.stderr


def test_the_contact_constants_are_pybullets():
    """The three numbers the numba backend copies from PyBullet, measured again on the installed PyBullet."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("probe_pybullet_contact", ROOT / "benchmarks" / "probe_pybullet_contact.py")
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)  # the benchmark's own measurement, loaded from its file
    found = probe.measure()
    assert found["erp"] == pytest.approx(CONTACT_ERP, rel=1e-6)
    assert found["slop"] == pytest.approx(CONTACT_SLOP, rel=1e-3)
    assert found["threshold"] == pytest.approx(CONTACT_THRESHOLD, rel=1e-6)
    assert found["friction"] == pytest.approx(load_character("mr_jello").friction, rel=1e-9)


@pytest.mark.parametrize("physics", [PhysicsConfig(time_step=1 / 480), PhysicsConfig(time_step=1 / 120),
                                     PhysicsConfig(ground_friction=0.5), PhysicsConfig(gravity=3.0)])
def test_agreement_holds_for_other_physics(physics):
    """The contact constants are per step and per metre, not tuned to 1/240 s: other time steps,
    ground friction and gravity agree as closely (measured: 3e-8 m at most)."""
    pybullet = gym.make("BSR/MrJelloTumble-v0", physics=physics).unwrapped
    numba = gym.make("BSR/MrJelloTumble-v0", physics=physics, backend="numba").unwrapped
    vectors = np.random.default_rng(0).uniform(-1, 1, (6, 250))
    np.testing.assert_allclose(numba.step_batch(vectors)[0], pybullet.step_batch(vectors)[0], atol=FITNESS_TOLERANCE)


def test_an_sb3_agent_learns_on_a_numba_twin():
    pytest.importorskip("stable_baselines3")
    result = optimizers.optimize("BSR/MrJelloJumpControl-v0", "ppo", steps=1500, seed=0, env_kwargs={"backend": "numba"})
    assert len(result.history) >= 2 and np.isfinite(result.best_fitness)
