"""Scenarios: pushes, horizons and bumpy ground in the env; the held-out robustness sets and report."""
import dataclasses
import json

import gymnasium as gym
import numpy as np
import pytest

from bsr_gym import optimizers
from bsr_gym import pretrained
from bsr_gym.robustness import (BUMPS, HELD_OUT_SEED, HELD_OUT_SIZE, PUSH_SPEEDS, PUSH_TIMES, START_SPEEDS, held_out,
                                robustness_report, training_scenarios)
from bsr_gym.scenarios import Ground, Push, Scenario, as_scenarios
from bsr_gym.sim.articulated import ArticulatedBody
from bsr_gym.sim.pushes import push_schedule
from bsr_gym.sim.world import PhysicsConfig, World
from bsr_gym.characters import load_character

from .conftest import twin_episode

REX = load_character("rex")

DT = 1 / 240


def com_velocity(body) -> np.ndarray:
    import pybullet as p

    c = body.world.client
    velocities = [p.getBaseVelocity(body.id, physicsClientId=c)[0]]
    velocities += [s[6] for s in p.getLinkStates(body.id, body.rod_links, computeLinkVelocity=True, physicsClientId=c)]
    return body.masses @ np.array(velocities) / body.masses.sum()


def test_a_velocity_push_changes_the_centre_of_mass_velocity_by_its_size():
    """Measured on the raw simulator state, not on the code's own bookkeeping."""
    world = World(PhysicsConfig(gravity=0.0))  # no gravity, no ground contact: only the push moves him
    body = ArticulatedBody(world, REX)
    lifted = type(body.rest)(**{**body.rest.__dict__, "base_position": (0.0, 0.0, 2.0)})
    kicks = push_schedule(body, [Push(time=10 * DT, velocity=(0.2, -0.1, 0.0))], DT)
    from bsr_gym.sim.articulated import ArticulatedMotion

    motion = ArticulatedMotion(body, lifted, 30, kicks=kicks)
    for i in range(30):
        q, qd = motion.read()
        motion.advance(np.zeros(20), q, qd)
        if i == 8:
            before = com_velocity(body)
    np.testing.assert_allclose(com_velocity(body) - before, (0.2, -0.1, 0.0), atol=1e-6)
    world.close()


def test_a_force_push_gives_the_impulse_force_times_duration():
    world = World(PhysicsConfig(gravity=0.0))
    body = ArticulatedBody(world, REX)
    lifted = type(body.rest)(**{**body.rest.__dict__, "base_position": (0.0, 0.0, 2.0)})
    force, duration = (0.0, 60.0, 0.0), 0.1
    from bsr_gym.sim.articulated import ArticulatedMotion

    motion = ArticulatedMotion(body, lifted, 60, kicks=push_schedule(body, [Push(time=0.0, force=force, duration=duration)], DT))
    for _ in range(60):
        q, qd = motion.read()
        motion.advance(np.zeros(20), q, qd)
    expected = np.array(force) * duration / REX.total_mass  # m/s
    # the force acts at the root, not at the figure's centre of mass, so it also turns him a little
    np.testing.assert_allclose(com_velocity(body), expected, rtol=1e-3, atol=2e-3)
    assert abs(com_velocity(body)[1] - expected[1]) < 1e-3
    world.close()


def test_a_start_push_replaces_the_characters_own_start_velocity_in_its_direction():
    env = gym.make("BSR/BobBiped-v0", scenarios=[{"start_speed": 0.3, "start_direction": 90.0, "horizon": 0.1}]).unwrapped
    start = env._start(env.scenarios[0])
    np.testing.assert_allclose(start.base_linear, (0.0, 0.3, 0.0), atol=1e-12)  # left, not Bob's 0.2 forward
    assert env._start(Scenario()) is env.start_state  # no start push: the env's own start
    env.close()


def test_scenarios_score_each_play_and_aggregate_as_asked():
    shipped = pretrained.load("rex-walk")
    scenarios = [{}, {"start_speed": 0.3, "start_direction": 180.0}, {"pushes": [{"time": 1.0, "velocity": [0, 0.3, 0]}]}]
    singles = []
    for s in scenarios:
        env = gym.make(shipped.env_id, scenarios=[s])
        env.reset(seed=0)
        singles.append(env.step(shipped.x)[1])
    plain = gym.make(shipped.env_id)
    plain.reset(seed=0)
    assert singles[0] == plain.step(shipped.x)[1] and shipped.matches(singles[0])  # the empty scenario is the env itself
    assert len(set(singles)) == 3  # each disturbance changes the motion
    for aggregate, expected in (("mean", np.mean(singles)), ("min", min(singles)), (0.5, np.median(singles))):
        env = gym.make(shipped.env_id, scenarios=scenarios, aggregate=aggregate)
        env.reset(seed=0)
        _, fitness, _, _, info = env.step(shipped.x)
        assert fitness == pytest.approx(expected, rel=1e-12)
        np.testing.assert_array_equal(info["scenarios"]["fitness"], singles)
        assert info["steps"] == info["scenarios"]["steps"].sum() and info["scenarios"]["forward"].shape == (3,)


def test_a_horizon_per_scenario_and_a_period_that_does_not_follow_the_episode():
    shipped = pretrained.load("rex-walk")  # time-based, found on the 1000-step episode
    long = gym.make(shipped.env_id, horizon=8.0).unwrapped
    assert long.n_steps == 1920 and long.genome.t_per == gym.make(shipped.env_id).unwrapped.genome.t_per
    short = gym.make(shipped.env_id).unwrapped
    long.evaluate(shipped.x)
    short.evaluate(shipped.x)
    # the same script: the first 1000 steps of the long motion are the short motion, bit for bit
    np.testing.assert_array_equal(long.last_trajectory.com[:101], short.last_trajectory.com)
    env = gym.make(shipped.env_id, scenarios=[{"horizon": 1.0}, {"horizon": 2.0}]).unwrapped
    _, info = env.evaluate(shipped.x)
    assert info["scenarios"]["steps"].tolist() == [240, 480]
    with pytest.raises(ValueError, match="not both"):
        gym.make(shipped.env_id, n_steps=100, horizon=2.0)


def test_bumpy_ground_is_deterministic_whatever_was_played_before():
    shipped = pretrained.load("rex-walk")
    bumpy = {"ground": {"bumps": 0.03, "seed": 4}, "horizon": 6.0}
    env = gym.make(shipped.env_id, scenarios=[bumpy, {"horizon": 6.0}]).unwrapped
    first = env.evaluate(shipped.x)[1]["scenarios"]["fitness"]
    for _ in range(2):
        env.evaluate(np.random.default_rng(0).uniform(-1, 1, 87))
    np.testing.assert_array_equal(env.evaluate(shipped.x)[1]["scenarios"]["fitness"], first)
    fresh = gym.make(shipped.env_id, scenarios=[bumpy]).unwrapped
    assert fresh.evaluate(shipped.x)[1]["scenarios"]["fitness"][0] == first[0]
    assert first[0] != first[1]  # the bumps were met
    ground = Ground(bumps=0.03, seed=4)
    centres, half = ground.blocks()
    assert 0.015 <= half[:, 2].min() * 2 and half[:, 2].max() * 2 <= 0.03
    np.testing.assert_allclose(ground.height_at(centres[:5, :2]), 2 * half[:5, 2])
    assert ground.height_at(np.zeros(2)) == 0.0  # flat where the figure starts


def test_bumps_are_felt_by_the_senses_and_the_feet():
    env = gym.make("BSR/BobBiped-v0", scenarios=[{"ground": {"bumps": 0.02, "flat_radius": 0.0, "coverage": 1.0},
                                                  "horizon": 0.2}]).unwrapped
    stage = env._stage(env.scenarios[0].ground)
    env.evaluate(np.zeros(env.genome.size))
    feet = stage.body.foot_positions()
    assert np.all(np.abs(feet[:, 2]) < 0.01)  # standing on the blocks: about zero above the ground under them
    policy = env.policy
    assert policy.senses.on_bumps and policy.senses.last_force.sum() > 0  # contact forces come from the blocks
    env.close()


@pytest.mark.parametrize("bad, says", [
    ([{"start_sped": 0.1}], "unknown Scenario fields"),
    ([{"pushes": [{"time": -1}]}], r"scenarios\[0\].pushes\[0\]"),
    ([{"pushes": [{"time": 1, "force": [1, 0, 0]}]}], "duration"),
    ([{"ground": {"bumps": 2}}], "bumps"),
    ([], "non-empty"),
    ("nominal", "non-empty list"),
])
def test_bad_scenarios_are_refused_naming_the_field(bad, says):
    with pytest.raises(ValueError, match=says):
        as_scenarios(bad)


def test_bad_aggregate_is_refused():
    with pytest.raises(ValueError, match="aggregate"):
        gym.make("BSR/RexWalk-v0", scenarios=[{}], aggregate="best")


def test_scenario_sets_round_trip_through_json_and_a_search_resumes_on_them(tmp_path):
    scenarios = training_scenarios(3, seed=7, horizon=1.0)
    assert as_scenarios(json.loads(json.dumps(scenarios))) == as_scenarios(scenarios)
    kwargs = {"scenarios": scenarios}
    whole = optimizers.optimize("BSR/RexWalk-v0", "shc", budget=12, seed=0, workers=1, env_kwargs=kwargs)
    optimizers.optimize("BSR/RexWalk-v0", "shc", budget=12, seed=0, workers=2, env_kwargs=kwargs, out=tmp_path / "r",
                        checkpoint_every=6, callback=lambda opt, history: len(history) < 6)
    resumed = optimizers.optimize("BSR/RexWalk-v0", "shc", budget=12, seed=0, workers=1, env_kwargs=kwargs,
                                  out=tmp_path / "r", resume=True)
    np.testing.assert_array_equal(resumed.history["fitness"], whole.history["fitness"])


def test_the_held_out_sets_are_fixed_and_never_trained_on():
    flat, bumpy = held_out("flat"), held_out("bumpy")
    assert len(flat) == len(bumpy) == HELD_OUT_SIZE >= 20 and held_out("flat") == flat
    for s in flat:
        assert START_SPEEDS[0] <= s.start_speed <= START_SPEEDS[1] and s.horizon == 20.0 and s.ground.flat
        (push,) = s.pushes
        assert PUSH_TIMES[0] <= push.time <= PUSH_TIMES[1] and push.velocity[2] == 0
        assert PUSH_SPEEDS[0] <= np.hypot(*push.velocity[:2]) <= PUSH_SPEEDS[1]
    assert len({s.start_direction for s in flat}) == HELD_OUT_SIZE  # any direction, not one
    assert [(s.start_speed, s.pushes) for s in bumpy] == [(s.start_speed, s.pushes) for s in flat]
    assert all(s.ground.bumps == BUMPS for s in bumpy)
    with pytest.raises(ValueError, match="held-out"):
        training_scenarios(4, seed=HELD_OUT_SEED)
    assert not {json.dumps(s.as_dict()) for s in flat} & {json.dumps(s) for s in training_scenarios(24, seed=1, horizon=20.0)}


def test_the_robustness_report_measures_survival_and_falls():
    shipped = pretrained.load("rex-walk")
    scenarios = [Scenario(horizon=3.0, name="calm"),
                 Scenario(horizon=3.0, name="shoved", pushes=(Push(time=1.0, velocity=(0.0, 4.0, 0.0)),))]
    report = robustness_report(shipped.env_id, shipped.x, shipped.env_kwargs, scenarios=scenarios)
    calm, shoved = report.results
    assert calm.survived and calm.seconds == 3.0 and calm.forward > 1.0 and calm.alternating_forward_footfalls > 2
    assert not shoved.survived and 1.0 < shoved.seconds < 3.0  # 4 m/s sideways knocks him over
    assert report.survival_rate == 0.5 and "survived 1 of 2" in report.lines()[-1]


def test_a_sequence_plays_as_one_motion_under_the_held_out_pushes():
    from bsr_gym.robustness import sequence_report

    segments = [(s.env_id, s.x, s.env_kwargs) for s in map(pretrained.load, pretrained.SEQUENCES["rex-walk-turn-walk"])]
    calm, shoved = sequence_report(segments, [Scenario(name="calm"),
                                              Scenario(name="shoved", pushes=(Push(time=5.0, velocity=(0.0, 4.0, 0.0)),))])
    assert calm.survived and calm.seconds == pytest.approx(3 * 1000 / 240)  # walk, turn, walk: 12.5 s
    assert not shoved.survived and shoved.fell_in == 1 and 5.0 < shoved.seconds < 3 * 1000 / 240  # in the turn


@pytest.mark.long
def test_the_robustness_command_prints_every_scenario_and_draws_the_plot(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    from bsr_gym import cli

    # the paper's Bob falls within 2.5 s of every held-out start (docs/results.md): the 24 plays are short
    assert cli.main(["robustness", "bob-biped", "--plot", str(tmp_path / "held-out.png")]) == 0
    out = capsys.readouterr().out
    assert out.count("held-out-flat-") == 24 and out.count(" FELL ") == 24 and "survived 0 of 24" in out
    assert (tmp_path / "held-out.png").read_bytes()[:4] == b"\x89PNG"
    assert cli.main(["robustness", "jello-jump"]) == 2 and cli.main(["robustness", "rex-walk", "--plot", "x.pdf"]) == 2
    assert cli.main(["robustness", "worm-crawl"]) == 2  # any lattice, not just Mr. Jello


def test_any_closed_loop_policy_plays_under_the_envs_scenarios():
    """play_policy: a policy holding the rest pose is the time-based controller that holds it, bit for bit."""
    scenario = Scenario(start_speed=0.3, start_direction=45.0, horizon=2.0, pushes=(Push(time=0.5, velocity=(0.1, 0, 0)),))
    env = gym.make("BSR/BobBiped-v0", controller="time").unwrapped
    held = env.play_policy(lambda i, q, body: np.zeros(20), scenario)
    script = env.play(env.genome.holding(), scenario)
    np.testing.assert_array_equal(held.com, script.com)
    assert held.fell and env.task.score(held) == env.task.score(script)  # pushed and held stiff, he topples


@pytest.mark.parametrize("ground", [Ground(), Ground(bumps=0.03, seed=2, flat_radius=0.0)])  # bumps under him at once
def test_a_twin_plays_a_scenario_as_the_one_step_env_plays_the_same_commands(ground):
    """reset(options={"scenario": ...}): the twin's episode is on the scenario's ground, from its start
    push, to its horizon, under its pushes, as the one-step env plays the commands the twin played."""
    scenario = Scenario(start_speed=0.2, start_direction=30.0, horizon=1.5, ground=ground,
                        pushes=(Push(time=0.6, velocity=(0.0, 0.3, 0.0)),))
    twin = gym.make("BSR/RexWalkControl-v0")
    env = twin.unwrapped
    twin.reset(seed=0, options={"scenario": scenario.as_dict()})  # a dict, as a JSON file gives it
    rng = np.random.default_rng(1)
    actions, episode_return, info, truncated = twin_episode(
        twin, lambda: (env.hold_action() + 0.3 * rng.normal(size=20)).clip(-1, 1))
    commands = np.repeat([env._command(np.asarray(a, float)) for a in actions], env.frame_skip, axis=0)
    one_step = env.motion_env
    played = one_step.play_policy(lambda i, q, body: commands[i], scenario)
    assert info["steps"] == played.steps and (truncated and played.steps == 360 or played.fell)  # 1.5 s at 240 Hz
    assert episode_return == pytest.approx(one_step.task.score(played)[0], rel=1e-9, abs=1e-12)
    with pytest.raises(ValueError, match="unknown reset options"):
        twin.reset(options={"scenarios": [scenario]})
    with pytest.raises(ValueError, match="a mass-spring lattice takes none"):
        gym.make("BSR/MrJelloJumpControl-v0").reset(options={"scenario": scenario})


def test_a_neural_policy_takes_the_held_out_pushes_through_its_twin():
    """A policy-search env's scenarios are episodes of its twin under them: the robustness report
    measures a neural policy as it does a BSR controller (here the zero policy, holding the start pose)."""
    scenarios = [Scenario(horizon=2.0, name="calm"),
                 Scenario(horizon=2.0, name="shoved", pushes=(Push(time=0.5, velocity=(0.0, 4.0, 0.0)),))]
    report = robustness_report("BSR/RexWalkPolicy-v0", np.zeros(1100), {"policy": "linear"}, scenarios=scenarios)
    calm, shoved = report.results
    assert calm.survived and calm.seconds == 2.0 and abs(calm.forward) < 0.05  # held still
    assert not shoved.survived and 0.5 < shoved.seconds < 2.0
    twin = gym.make("BSR/RexWalkControl-v0")
    twin.reset(seed=0, options={"scenario": scenarios[1]})
    total, done = 0.0, False
    while not done:
        _, reward, terminated, truncated, _ = twin.step(twin.unwrapped.hold_action())
        total, done = total + reward, terminated or truncated
    assert shoved.fitness == pytest.approx(total, abs=1e-12)


def test_an_agents_final_policy_takes_the_held_out_pushes_through_its_twin(tmp_path):
    """bsr-gym robustness RUN of a per-step agent: its final policy on each scenario (policy_episode
    with the twin's scenario option); with no push and the twin's own horizon, that is its last
    evaluation's episode, to the last bit."""
    pytest.importorskip("stable_baselines3")
    from bsr_gym.robustness import agent_robustness_report

    optimizers.optimize("BSR/RexWalkControl-v0", "ppo", steps=2000, seed=0, out=tmp_path, n_steps=64, batch_size=32)
    scenarios = [Scenario(name="as trained"), Scenario(horizon=2.0, name="shoved",
                                                       pushes=(Push(time=0.5, velocity=(0.0, 4.0, 0.0)),))]
    trained, shoved = agent_robustness_report(tmp_path, scenarios=scenarios).results
    assert trained.fitness == optimizers.RunFolder(tmp_path).evaluations()["return"][-1]
    assert trained.survived == (trained.seconds == 1000 / 240) and not shoved.survived and 0.5 < shoved.seconds < 2.0


def test_a_twin_made_with_scenarios_draws_one_each_episode_and_plays_it_as_if_named():
    """scenarios=[...] on a twin: each reset that names none draws one with the env's generator (a
    seed gives the same draws), its episode is that scenario's, and an episode in flight replays on
    a new twin (the driver's exact resume) under the same draw."""
    from bsr_gym.optimizers.agents.twin_episodes import EpisodeLog

    scenarios = training_scenarios(4, 1, horizon=1.0)
    draws = []
    for _ in range(2):
        twin = gym.make("BSR/RexWalkControl-v0", scenarios=scenarios)
        draws.append([twin.reset(seed=5)[1]["scenario"]] + [twin.reset()[1]["scenario"] for _ in range(7)])
    assert draws[0] == draws[1] and len(set(draws[0])) > 1 and set(draws[0]) <= {s["name"] for s in scenarios}
    named = gym.make("BSR/RexWalkControl-v0")
    rng = np.random.default_rng(0)
    actions = [(twin.unwrapped.hold_action() + 0.3 * rng.normal(size=20)).clip(-1, 1) for _ in range(48)]

    def played(env) -> tuple[float, int]:
        replay = iter(actions)
        _, total, info, _ = twin_episode(env, lambda: next(replay, actions[-1]))
        return total, info["steps"]

    for _ in range(3):  # drawn, and named: the same episode
        drawn = twin.reset()[1]["scenario"]
        named.reset(options={"scenario": next(s for s in scenarios if s["name"] == drawn)})
        assert played(twin) == played(named)
    assert named.reset(options={"scenario": scenarios[0]})[1]["scenario"] == "nominal"  # named beats drawn
    logged = EpisodeLog(gym.make("BSR/RexWalkControl-v0", scenarios=scenarios))
    logged.reset(seed=9)
    logged.reset()  # the second episode's draw comes from the generator as the first left it
    for action in actions[:10]:
        logged.step(action)
    fresh = EpisodeLog(gym.make("BSR/RexWalkControl-v0", scenarios=scenarios))
    fresh.restore(logged.state())
    np.testing.assert_array_equal(fresh.step(actions[10])[0], logged.step(actions[10])[0])
    assert fresh.unwrapped.motion.n_steps == logged.unwrapped.motion.n_steps == 240
    assert fresh.reset()[1] == logged.reset()[1]  # and the generators go on alike


def test_a_twins_scenarios_are_refused_where_they_would_be_ignored():
    with pytest.raises(ValueError, match="takes no aggregate"):
        gym.make("BSR/RexWalkControl-v0", aggregate="min")  # the one-step env would take it and never use it
    with pytest.raises(ValueError, match=r"scenarios\[0\]: horizon"):
        gym.make("BSR/RexWalkControl-v0", scenarios=[{"horizon": -1}])
    with pytest.raises(ValueError, match="non-empty list"):
        gym.make("BSR/BobBipedControl-v0", scenarios=[])
    with pytest.raises(ValueError, match="a mass-spring lattice takes none"):
        gym.make("BSR/MrJelloJumpControl-v0", scenarios=training_scenarios(2, 1))
    with pytest.raises(ValueError, match="not in twin_kwargs"):  # it would play the same draw every evaluation
        gym.make("BSR/RexWalkPolicy-v0", twin_kwargs={"scenarios": training_scenarios(2, 1)})


def test_an_agent_trained_on_scenarios_is_judged_on_each_of_them(tmp_path):
    """A per-step agent on a twin that draws scenarios: its evaluations are the mean of its
    deterministic policy's returns over them, each once, and its run folder replays that figure;
    ``policy_episode`` alone plays the task's own episode."""
    pytest.importorskip("stable_baselines3")
    from bsr_gym.optimizers.agents.twin_episodes import policy_episode, policy_return

    scenarios = [Scenario(horizon=0.1, name="calm"),
                 Scenario(horizon=0.2, name="shoved", pushes=(Push(time=0.05, velocity=(0.0, 4.0, 0.0)),))]
    optimizers.optimize("BSR/RexWalkControl-v0", "ppo", steps=3000, seed=0, out=tmp_path, n_steps=64, batch_size=32,
                        env_kwargs={"scenarios": scenarios})
    lengths = np.diff(optimizers.load_history(tmp_path)["steps"], prepend=0)
    # 24 or 48 physics steps, or a fall (checked every 10): never the task's own 1000 steps
    assert set(lengths) <= {10, 20, 24, 30, 40, 48} and {24, 48} <= set(lengths)
    each = [policy_episode(tmp_path, scenario=s) for s in scenarios]
    last = optimizers.RunFolder(tmp_path).evaluations()["return"][-1]
    assert last == float(np.mean([e.episode_return for e in each])) == policy_return(tmp_path)
    assert each[0].horizon == 24 and each[1].horizon == 48 and policy_episode(tmp_path).horizon == 1000


def test_a_report_without_footfalls_plays_the_same_motions_and_counts_none():
    """``footfalls=False`` (survival only, as the robust bars ask) records no poses and counts no
    footfalls; every other measure of every scenario is the same."""
    from bsr_gym import pretrained
    from bsr_gym.robustness import held_out, robustness_report

    shipped = pretrained.load("rex-walk")
    scenarios = [dataclasses.replace(s, horizon=3.0) for s in held_out("flat")[:2]]
    counted = robustness_report(shipped.env_id, shipped.x, shipped.env_kwargs, scenarios=scenarios)
    survival = robustness_report(shipped.env_id, shipped.x, shipped.env_kwargs, scenarios=scenarios, footfalls=False)
    assert any(r.alternating_forward_footfalls > 0 for r in counted.results)
    for a, b in zip(counted.results, survival.results):
        assert b.alternating_forward_footfalls == 0
        assert (a.survived, a.seconds, a.forward, a.sideways, a.fitness) == (b.survived, b.seconds, b.forward, b.sideways,
                                                                           b.fitness)
        np.testing.assert_array_equal(a.com_xy, b.com_xy)
