"""The sensor BSR controller (paper §2.2): senses, arbitration, default, and the relevance heuristic."""
import gymnasium as gym
import numpy as np
import pytest

from bsr_gym.controllers.sensor_bsr import SensorBSR, SensorRule
from bsr_gym.envs.articulated import ArticulatedEnv
from bsr_gym.optimizers.searches.mutation import Mutator, relevance_rule


def test_parameter_counts_match_the_paper(capsys):
    counts = {(c, t): ArticulatedEnv(c, t, controller="sensor").genome.size
              for c, t in (("bob", "biped_walk"), ("rex", "walk"), ("cujo", "bound"))}
    with capsys.disabled():
        print("\nsensor BSR parameter counts:", counts)
    assert counts[("bob", "biped_walk")] == 880  # 34 senses: 10 x (2 x 34 + 20)
    assert counts[("rex", "walk")] == 1280  # 54 senses: 12 contact points
    assert gym.make("BSR/BobBiped-v0").unwrapped.controller_kind == "sensor"  # Bob's default, as in the paper
    assert gym.make("BSR/RexWalk-v0").unwrapped.controller_kind == "time"


def test_senses_are_named_normalized_and_filtered():
    env = ArticulatedEnv("bob", "biped_walk", controller="sensor", record_senses=True)
    senses = env.senses
    assert senses.size == 34 and senses.names[0] == "com_height" and senses.names[-1].startswith("angle.")
    _, info = env.evaluate(np.random.default_rng(0).uniform(-1, 1, 880))
    path = info["senses"]
    assert path.shape == (1000 // 10, 34) and info["senses_recorded"] <= 100
    # standing at the start: up vector along the root's z; the centre of mass at its rest height,
    # which the documented range (0 to 1.5 x the rest height onto [-1, 1]) puts at 1/3
    assert path[0, senses.names.index("up.z")] == pytest.approx(1.0)
    assert path[0, 0] == pytest.approx(1 / 3, abs=1e-3)
    # the velocity range is +-3 m/s: Bob's 0.2 m/s start push reads 0.2 / 3 along his forward axis
    assert path[0, senses.names.index("velocity.x")] == pytest.approx(0.2 / 3, abs=1e-3)


def _box(n, low, high, angle):
    return SensorRule((low,) * n, (high,) * n, (angle,) * 2)


def test_arbitration_picks_the_most_specific_stimulus_and_default_keeps_the_last_targets():
    class FixedSenses:
        def __init__(self):
            self.values = iter([np.full(3, 0.1), np.full(3, 0.6), np.full(3, 0.95), np.full(3, -0.5)])

        def reset(self):
            pass

        def set_period(self, period):
            pass

        def read(self, q):
            return next(self.values)

    rules = (_box(3, -0.2, 0.9, 1.0), _box(3, 0.0, 0.2, 2.0), _box(3, 0.5, 1.0, 3.0))
    policy = SensorBSR(rules).policy(FixedSenses(), np.zeros(2), dt=1.0)  # dt >> tau: commands jump; reads every step
    angles = lambda: None  # noqa: E731 (the fixed senses ignore the joints)
    assert policy(0, angles)[0] == pytest.approx(2.0)  # 0.1 is in rules 0 and 1; rule 1 is smaller
    assert policy(1, angles)[0] == pytest.approx(3.0)  # 0.6 in rules 0 and 2; rule 2 is smaller
    assert policy(2, angles)[0] == pytest.approx(3.0)  # 0.95: only rule 2
    assert policy(3, angles)[0] == pytest.approx(3.0)  # -0.5: no stimulus, the last targets hold
    np.testing.assert_array_equal(policy.fired, [False, True, True])


def test_no_rule_firing_holds_the_start_pose():
    env = ArticulatedEnv("rex", "walk", controller="sensor")
    empty = env.genome.encode(SensorBSR(tuple(SensorRule((1.0,) * 54, (1.0,) * 54, (0.5,) * 20) for _ in range(10))))
    fitness, info = env.evaluate(empty)
    assert not info["rules_fired"].any() and not info["fell"] and abs(info["forward"]) < 0.02


@pytest.mark.parametrize("character, task", [("bob", "biped_walk"), ("rex", "walk")])
def test_a_relevance_heuristic_rule_always_fires(character, task):
    env = ArticulatedEnv(character, task, controller="sensor", record_senses=True, n_steps=400)
    rng = np.random.default_rng(2024)
    for trial in range(15):
        x = rng.uniform(-1, 1, env.genome.size)
        _, info = env.evaluate(x)
        for _ in range(2):  # also on a parent whose rules already fire
            child = x.copy()
            rule = relevance_rule(child, env.genome, rng, info)
            _, child_info = env.evaluate(child)
            assert child_info["rules_fired"][rule], (trial, rule, child_info["rules_fired"])
            x, info = child, child_info


def test_sensor_mutation_creeps_or_adds_a_relevant_rule():
    env = ArticulatedEnv("bob", "biped_walk", controller="sensor", record_senses=True, n_steps=200)
    mutate = Mutator(env.genome, np.random.default_rng(0))
    assert mutate.needs_infos and mutate.enrich_rounds == 4
    x = np.random.default_rng(1).uniform(-1, 1, 880)
    _, info = env.evaluate(x)
    touched = [set(env.genome.rule_of[np.flatnonzero(mutate(x, info) != x)]) for _ in range(300)]
    assert all(len(t) == 1 for t in touched)  # one rule either way


def test_population_enrichment_makes_rules_fire_and_the_driver_records_senses():
    from bsr_gym import optimizers
    env_kwargs = {"n_steps": 200}
    genome = gym.make("BSR/BobBiped-v0", **env_kwargs).unwrapped.genome
    opt = optimizers.make("sphc", genome, seed=0, initial=6, population=6)
    assert opt.needs_infos
    # 6 random controllers, then 4 rounds of relevance mutation of all 6: 30 evaluations
    optimizers.optimize("BSR/BobBiped-v0", opt, budget=30, workers=1, env_kwargs=env_kwargs)
    assert len(opt.ranked) == 6
    for _, _, _, info in opt.ranked:
        assert "senses" in info  # the driver asked the env to record them
        assert info["rules_fired"].any()  # random sensor controllers fire nothing; enriched ones do


def test_the_relevance_rule_contains_a_point_of_the_path_and_is_the_most_specific_there():
    """docs/optimizers.md: the new stimulus spans from a point s of the parent's sense path to s + l d
    (l in [0.5, 2], d the path's local direction) plus a margin of 0.02-0.15 per sense, halved until
    it is the most specific stimulus containing s. Here every other rule is the path's tight
    bounding box, more specific than a first try, so only the halving can make it win."""
    from bsr_gym.optimizers.searches.mutation import relevance_rule

    genome = ArticulatedEnv("bob", "biped_walk", controller="sensor").genome
    n, rng = genome.n_senses, np.random.default_rng(5)
    path = np.cumsum(rng.normal(0, 0.01, (50, n)), axis=0) * 0.5
    for trial in range(20):
        box = SensorRule(tuple(path.min(axis=0)), tuple(path.max(axis=0)), (0.0,) * 20)
        x = genome.encode(SensorBSR((box,) * 10))
        info = {"senses": path, "senses_recorded": len(path), "rules_fired": np.ones(10, bool)}
        rule = relevance_rule(x, genome, rng, info)
        controller = genome.decode(x)
        low, high = np.array(controller.rules[rule].low), np.array(controller.rules[rule].high)
        inside = [s for s in path if np.all((low <= s) & (s <= high))]
        assert inside, trial  # it contains a point of the path
        width = np.log(np.maximum(high - low, 1e-6)).sum()

        def wins_at(point) -> bool:  # no other stimulus there is as specific
            return all(np.log(np.maximum(np.array(r.high) - np.array(r.low), 1e-6)).sum() > width
                       for other, r in enumerate(controller.rules)
                       if other != rule and np.all((np.array(r.low) <= point) & (point <= np.array(r.high))))
        assert any(wins_at(point) for point in inside), trial
        # as wide as documented at most: a reach of 2 steps of the path plus a margin of 0.15 a side
        assert np.all(high - low <= 2 * np.abs(np.diff(path, axis=0)).max(axis=0) * 2 + 0.3 + 1e-12)


def test_a_relevance_rule_without_rivals_has_the_documented_margins():
    """With no other stimulus at the path, no halving: each sense's bounds are the point and the
    point plus l d (l in [0.5, 2]), widened by a margin in [0.02, 0.15] on each side."""
    from bsr_gym.optimizers.searches.mutation import relevance_rule

    genome = ArticulatedEnv("bob", "biped_walk", controller="sensor").genome
    n, rng = genome.n_senses, np.random.default_rng(6)
    path = np.cumsum(rng.normal(0, 0.01, (50, n)), axis=0) * 0.5
    far = SensorRule((0.95,) * n, (1.0,) * n, (0.0,) * 20)  # nowhere near the path
    step = np.abs(np.diff(path, axis=0)).max(axis=0)
    for trial in range(20):
        x = genome.encode(SensorBSR((far,) * 10))
        rule = relevance_rule(x, genome, rng, {"senses": path, "senses_recorded": 50, "rules_fired": np.ones(10, bool)})
        r = genome.decode(x).rules[rule]
        width = np.array(r.high) - np.array(r.low)
        assert np.all(width >= 2 * 0.02 - 1e-12), trial
        assert np.all(width <= 2 * 0.15 + 2.0 * 2 * step + 1e-12), trial  # d spans two steps of the path


def test_the_compiled_arbitration_and_filter_give_numpy_s_answers_to_the_bit():
    """The sensor loop's compiled kernels against the numpy they replaced: the rule chosen (ties to
    the lower index, on a bound exactly, a NaN sense inside none) and the filtered senses' floats."""
    from bsr_gym.controllers.sensor_bsr import _arbitrate
    from bsr_gym.sim.senses import _filter

    rng = np.random.default_rng(0)
    for trial in range(300):
        rules, senses = int(rng.integers(1, 12)), int(rng.integers(1, 40))
        a, b = rng.uniform(-1, 1, (2, rules, senses))
        low, high = np.minimum(a, b), np.maximum(a, b)
        low[rng.random(low.shape) < 0.3] = -1.0  # wide boxes, so that several hold a point
        high[rng.random(high.shape) < 0.3] = 1.0
        if trial % 3 == 0:  # identical boxes: a tie
            low[-1], high[-1] = low[0], high[0]
        volume = np.log(np.maximum(high - low, 1e-6)).sum(axis=1)
        s = rng.uniform(-0.3, 0.3, senses)
        if trial % 5 == 0:
            s[0] = low[0, 0]  # on a bound: inside
        if trial % 7 == 0:
            s[-1] = np.nan
        inside = np.maximum(low - s, s - high).max(axis=1) <= 0.0
        expected = int(np.argmin(np.where(inside, volume, np.inf))) if inside.any() else -1
        assert _arbitrate(low, high, volume, s) == expected

        n = int(rng.integers(1, 5))
        raw, q = rng.normal(0, 50, 10 + 2 * n + senses), rng.normal(0, 1, senses)
        last, center, scale = rng.normal(0, 50, n), rng.normal(0, 1, raw.size), rng.uniform(0.01, 2, raw.size)
        previous, dt, keep = rng.normal(0, 1, raw.size), 1 / 48, np.exp(-1 / 48 / 0.05)
        reference = raw.copy()
        force, impulse = reference[10:10 + n], reference[10 + n:10 + 2 * n]
        np.subtract(force, last, out=impulse)
        np.maximum(impulse, 0.0, out=impulse)
        impulse *= dt
        reference[10 + 2 * n:] = q
        normalized = (reference - center) * scale
        for first in (True, False):
            filtered = normalized if first else normalized + (previous - normalized) * keep
            into, last_force = previous.copy(), last.copy()
            out = _filter(raw.copy(), n, q, last_force, dt, center, scale, into, keep, first)
            np.testing.assert_array_equal(into, filtered)
            np.testing.assert_array_equal(out, np.clip(filtered, -1.0, 1.0))
            np.testing.assert_array_equal(last_force, force)
