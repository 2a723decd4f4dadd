"""Every registered optimizer through optimize(), the registry, and the paper's mutations."""
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from bsr_gym import optimizers
from bsr_gym.controllers.mass_spring_bsr import MassSpringBSR
from bsr_gym.optimizers.searches.mutation import Mutator, rule_mutation, table_operator

ROOT = Path(__file__).resolve().parents[1]
SMALL = {"sphc": {"initial": 12, "population": 4}, "sphc-random": {"population": 4}}


@pytest.mark.parametrize("name", optimizers.available())
def test_every_optimizer_runs_deterministically_with_full_history(name):
    budget = 24
    runs = [optimizers.optimize("BSR/MrJelloJump-v0", name, budget=budget, seed=7, workers=1, **SMALL.get(name, {})) for _ in range(2)]
    result = runs[0]
    h = result.history
    np.testing.assert_array_equal(h["index"], np.arange(budget))
    np.testing.assert_array_equal(h["best"], np.maximum.accumulate(h["fitness"]))
    assert (np.diff(h["elapsed"]) >= 0).all() and (np.diff(h["cpu"]) >= 0).all() and h["cpu"][-1] > 0
    assert result.best_fitness == h["best"][-1] and np.isfinite(result.best_fitness)
    assert result.best_x.shape == (250,) and np.abs(result.best_x).max() <= 1
    assert isinstance(result.controller, MassSpringBSR)
    np.testing.assert_array_equal(runs[1].history["fitness"], h["fitness"])  # same seed, same run
    np.testing.assert_array_equal(runs[1].best_x, result.best_x)


def test_cpu_time_counts_the_workers():
    """``cpu`` is the run's CPU seconds, its workers' included: with 2 workers nearly all of it is
    theirs, more than this process spent (on a shared machine wall time would count other jobs)."""
    import time

    own = time.process_time()
    result = optimizers.optimize("BSR/BobBiped-v0", "random", budget=24, seed=0, workers=2)
    own = time.process_time() - own
    cpu = result.history["cpu"]
    assert (np.diff(cpu) >= 0).all() and cpu[-1] > own


def test_worker_count_does_not_change_the_result(tmp_path):
    serial = optimizers.optimize("BSR/MrJelloJump-v0", "sphc", budget=16, seed=3, initial=8, population=4, batch_size=4,
                                 workers=1)
    parallel = optimizers.optimize("BSR/MrJelloJump-v0", "sphc", budget=16, seed=3, initial=8, population=4, batch_size=4,
                                   workers=2, out=tmp_path)
    np.testing.assert_array_equal(serial.history["fitness"], parallel.history["fitness"])
    assert {"config.json", "history.csv", "best.json"} <= {p.name for p in tmp_path.iterdir()}
    np.testing.assert_array_equal(optimizers.load_history(tmp_path)["fitness"], parallel.history["fitness"])


# an SB3 agent on the one-step env and on a twin; PPO's one-step fitnesses moved by 1e-11 between
# 1 and 2 torch threads (its initial weights by 3e-7) before the agents ran on one thread
AGENT_RUNS = {"ppo one-step": ("BSR/MrJelloJump-v0", "ppo", {"budget": 160, "workers": 1, "env_kwargs": {"n_steps": 120}}),
              "sac one-step": ("BSR/MrJelloJump-v0", "sac", {"budget": 120, "workers": 1, "env_kwargs": {"n_steps": 120}}),
              "ppo per-step": ("BSR/MrJelloJumpControl-v0", "ppo", {"steps": 96 * 40, "n_steps": 64, "batch_size": 32,
                                                                    "env_kwargs": {"n_steps": 96}})}


@pytest.mark.parametrize("run", AGENT_RUNS)
def test_an_agent_s_result_does_not_depend_on_torch_s_thread_count(run):
    """torch defaults to one thread per core, so without this a seed's run would differ between machines."""
    torch = pytest.importorskip("torch")
    env_id, agent, kwargs = AGENT_RUNS[run]
    threads, runs = torch.get_num_threads(), []
    try:
        for count in (1, 3):
            torch.set_num_threads(count)
            runs.append(optimizers.optimize(env_id, agent, seed=3, **kwargs).history["fitness"])
            assert torch.get_num_threads() == count  # the caller's setting is given back
    finally:
        torch.set_num_threads(threads)
    np.testing.assert_array_equal(runs[0], runs[1])


SEARCHES = ("random", "shc", "sa", "sphc", "sphc-random", "cmaes")  # the agents: the test above


def test_every_built_in_search_is_in_the_blas_thread_test():
    from bsr_gym.optimizers.base import NEEDS_EXTRA, registered

    assert set(SEARCHES) == set(registered()) - set(NEEDS_EXTRA)


@pytest.mark.parametrize("name", SEARCHES)
def test_a_search_s_result_does_not_depend_on_the_blas_thread_count(name):
    """OpenBLAS defaults to one thread per core and splits its larger products over them in
    another order of sums; CMA-ES's run moved by 1e-12 from evaluation 63 of this one between one
    and two threads before pycma ran on one."""
    from threadpoolctl import threadpool_limits

    runs = []
    for count in (1, 2):
        with threadpool_limits(count, user_api="blas"):
            runs.append(optimizers.optimize("BSR/MrJelloJump-v0", name, seed=1, budget=130, workers=1,
                                            env_kwargs={"backend": "numba"}).history["fitness"])
    np.testing.assert_array_equal(runs[0], runs[1])


# SA's temperatures are in fitness units; this jump's fitnesses are centimetres, so it starts cooler
BEAT_RANDOM = {"shc": {}, "sa": {"t_init": 1e-3, "t_final": 1e-5}, "sphc": {"initial": 30, "population": 10},
               "sphc-random": {"population": 10}, "cmaes": {}}
SEEDS = 8


@pytest.fixture(scope="module")
def cheap_runs():
    """Best fitness after 400 evaluations on a cheap jump (300 steps, 3 rules: 75 parameters), 8 seeds.

    Measured: every search's median best is 2.5-14 times random search's, and each beats it at
    p <= 0.001 (one-sided Mann-Whitney U, 8 seeds against 8), ten times below the test's bar. With
    150 steps (0.6 s, too short to leave the ground) or 6 seeds the margins were too thin to test.
    On the compiled backend (the same motions to 1e-9, 15 times faster, the same margins): on
    PyBullet these 19,200 evaluations were the suite's slowest part (441 s in a run beside a search).
    """
    # aperiodic over the short episode
    env_kwargs = {"n_steps": 300, "n_rules": 3, "t_per": 300 / 240, "backend": "numba"}
    names = {"random": {}, **BEAT_RANDOM}
    return {
        name: [optimizers.optimize("BSR/MrJelloJump-v0", name, budget=400, seed=s, env_kwargs=env_kwargs,
                                   workers=1, **hp).best_fitness
               for s in range(SEEDS)]
        for name, hp in names.items()
    }


@pytest.mark.xdist_group("beat-random")  # on one pytest worker: the runs are made once, not once per worker
@pytest.mark.parametrize("name", list(BEAT_RANDOM))
def test_searches_beat_random_search(cheap_runs, name):
    """One-sided Mann-Whitney U over 8 seeds each: p < 0.01 that the search's best beats random's,
    and its median best at least twice random's."""
    p = mannwhitneyu(cheap_runs[name], cheap_runs["random"], alternative="greater").pvalue
    assert p < 0.01, (name, cheap_runs[name], cheap_runs["random"], p)
    assert np.median(cheap_runs[name]) > 2 * np.median(cheap_runs["random"])


def test_registry_refuses_duplicates_and_unknown_names():
    class Impostor(optimizers.Optimizer):
        name = "shc"

        def ask(self, n):
            return np.zeros((n, self.dim))

        def update(self, x, fitness, infos):
            pass

    with pytest.raises(ValueError, match="already registered"):
        optimizers.register(Impostor)
    with pytest.raises(ValueError, match="unknown optimizer 'nope'; available: .*cmaes.*shc"):
        optimizers.make("nope", np.zeros(3))


def test_external_plugin_is_found_through_its_entry_point(tmp_path):
    """The example package, advertised as an installed distribution would be."""
    dist = tmp_path / "bsr_plugin_example-0.1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: bsr-plugin-example\nVersion: 0.1.0\n")
    (dist / "entry_points.txt").write_text("[bsr_gym.optimizers]\none-plus-one = bsr_plugin_example:OnePlusOne\n")
    code = textwrap.dedent("""
        from bsr_gym import optimizers
        assert "one-plus-one" in optimizers.available(), optimizers.available()
        r = optimizers.optimize("BSR/MrJelloJump-v0", "one-plus-one", budget=6, seed=1, workers=1)
        print(r.optimizer, len(r.history))
    """)
    paths = f"{tmp_path}{':'}{ROOT / 'examples' / 'plugin_optimizer'}"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PYTHONPATH": paths, "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert "one-plus-one 6" in out.stdout


WARM_STARTS = ["shc", "sa", "sphc", "sphc-random", "cmaes"]


@pytest.mark.parametrize("name", WARM_STARTS)
def test_a_warm_start_begins_at_x0(name):
    """A hill climber's first evaluation is x0 itself (so the run never does worse); CMA-ES's first mean is x0."""
    from bsr_gym import pretrained

    jump = pretrained.load("jello-jump")
    result = optimizers.optimize(jump.env_id, name, budget=4, seed=0, workers=1, x0=jump.x, **SMALL.get(name, {}))
    if name == "cmaes":
        opt = optimizers.make("cmaes", gym.make(jump.env_id).unwrapped.genome, x0=jump.x)
        # pycma keeps its mean in the coordinates of its bound transform
        np.testing.assert_array_equal(opt.es.boundary_handler.transform(opt.es.mean), jump.x)
        # its first samples lie around x0, not around the centre: the run started there
        first = opt.ask(opt.batch_size)
        assert np.linalg.norm(first - jump.x, axis=1).max() < np.linalg.norm(first, axis=1).min()
        assert result.best_fitness > 0.2  # near a jump of 0.486; random controllers score about 0.01
    else:
        assert jump.matches(result.history["fitness"][0])  # its first evaluation is x0
        assert result.best_fitness >= result.history["fitness"][0]


def test_bad_x0_is_refused_with_the_expected_form():
    space = gym.spaces.Box(-1.0, 1.0, (3,))
    for x0, says in (([0.1, 0.2], "x0 must be a finite array of shape \\(3,\\) in \\[-1, 1\\]; got shape \\(2,\\)"),
                     ([0.1, np.nan, 0.0], "1 non-finite entries"), ("abc", "cannot convert it to floats")):
        with pytest.raises(ValueError, match=says):
            optimizers.make("sphc", space, x0=x0)
    np.testing.assert_array_equal(optimizers.make("shc", space, x0=[0.1, 2.0, -3.0]).x0, [0.1, 1.0, -1.0])  # clipped, as actions are
    with pytest.raises(ValueError, match="x0"):  # a search with no start point says so
        optimizers.make("random", space, x0=[0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def genome():
    return gym.make("BSR/MrJelloJump-v0").unwrapped.genome


# The paper's Table 1, written out here (not read from bsr_gym.optimizers.searches.mutation): probability, action,
# what it changes, and how much of it: one entry, or every rest length of one rule
PAPER_TABLE_1 = [(0.1, "creep", "time", "one"), (0.2, "creep", "rest_length", "one"),
                 (0.2, "creep", "rest_length", "rule"), (0.1, "randomize", "time", "one"),
                 (0.2, "randomize", "rest_length", "one"), (0.2, "randomize", "rest_length", "rule")]


@pytest.mark.parametrize("operator", range(len(PAPER_TABLE_1)))
def test_each_table_1_operator_changes_only_what_it_should(genome, operator):
    rng = np.random.default_rng(operator)
    _, action, kind, scope = PAPER_TABLE_1[operator]
    for _ in range(50):
        x = rng.uniform(-1, 1, genome.size)
        child = x.copy()
        where = table_operator(child, genome, rng, 0.1, operator)
        changed = np.flatnonzero(child != x)
        assert set(changed) <= set(where)
        assert (genome.kinds[where] == kind).all()
        assert len(set(genome.rule_of[where])) == 1  # one rule
        assert len(where) == (1 if scope == "one" else 24)
        if action == "creep":
            assert np.abs(child - x).max() < 0.6  # small changes


def test_table_1_frequencies(genome):
    """Over 12,000 mutations each of Table 1's six operators is applied as often as the paper says,
    within 4 binomial standard deviations. With a creep of 1e-6 a creep moves its entries by about
    1e-6 and a randomization by about 1, so each mutation tells which operator made it."""
    rng = np.random.default_rng(0)
    draws = 12000
    mutate = Mutator(genome, rng, creep=1e-6)
    x = np.zeros(genome.size)
    counts = {}
    for _ in range(draws):
        child = mutate(x)
        changed = np.flatnonzero(child != x)
        action = "creep" if np.abs(child - x).max() < 1e-3 else "randomize"
        kind = "time" if (genome.kinds[changed] == "time").all() else "rest_length"
        key = (action, kind, "rule" if len(changed) > 1 else "one")
        counts[key] = counts.get(key, 0) + 1
    assert set(counts) == {row[1:] for row in PAPER_TABLE_1}
    for p, *key in PAPER_TABLE_1:
        sd = np.sqrt(draws * p * (1 - p))
        assert abs(counts[tuple(key)] - draws * p) < 4 * sd, (key, p, counts)


def test_rule_mutation_creeps_one_rule_and_resets_one_a_fifth_of_the_time(genome):
    rng = np.random.default_rng(1)
    x = np.zeros(genome.size)
    rules_touched = [len(set(genome.rule_of[np.flatnonzero(rule_mutation(x, genome, rng, 0.1) != x)])) for _ in range(3000)]
    two = np.mean(np.array(rules_touched) == 2)
    assert set(rules_touched) <= {1, 2}
    assert 0.2 * 0.9 - 0.03 < two < 0.2 + 0.03  # a reset lands on the crept rule 1 time in 10


@pytest.mark.parametrize("name", optimizers.available())
def test_asking_any_number_of_candidates_works_at_every_dimension(name):
    """The driver asks fewer than a generation when a steps budget nears its end and evaluations
    end early (falls); callers ask what suits their workers. Every optimizer serves 1..n candidates
    in the box, told or not, at the dimension of Bob's sensor controller (pycma's TPA from D=300
    once failed on the second ask of a generation, ending a search)."""
    space = gym.spaces.Box(-1.0, 1.0, (320,))
    opt = optimizers.make(name, space, seed=0, budget=400, **{**SMALL, "ppo": {"n_envs": 4}}.get(name, {}))
    rng = np.random.default_rng(0)
    asked = 0
    for n in [1, 5, opt.batch_size + 3, 2, 1, opt.batch_size, 7, 3] * 4:
        x = opt.ask(n)
        assert 1 <= len(x) <= n and x.shape[1:] == (320,) and np.abs(x).max() <= 1
        opt.tell(x, rng.normal(size=len(x)))
        asked += len(x)
    opt.close()
    assert opt.evaluations == asked and np.isfinite(opt.best_fitness)


def test_cmaes_says_when_a_generation_is_asked_for_again_before_it_is_told():
    opt = optimizers.make("cmaes", gym.spaces.Box(-1.0, 1.0, (4,)), seed=0)
    x = opt.ask(opt.batch_size)
    with pytest.raises(RuntimeError, match="tell their fitness before asking again"):
        opt.ask(1)
    opt.tell(x, np.zeros(len(x)))
    assert len(opt.ask(opt.batch_size)) == opt.batch_size
