"""What each search computes, on cases small enough to check by hand: which mutant a hill climber
keeps, with what probability annealing keeps a worse one and how it cools, how the population
climbers select and whom they drop, what random search returns, and which way CMA-ES goes.
No env is simulated: the fitness values are told directly."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from bsr_gym import optimizers

BOX = gym.spaces.Box(-1.0, 1.0, (3,))


class FixedDraw:
    """Stands in for a generator whose next uniform draw is known."""

    def __init__(self, u: float) -> None:
        self.u = u

    def random(self) -> float:
        return self.u


def climber(name: str, **hp):
    opt = optimizers.make(name, BOX, seed=0, **hp)
    start = opt.ask(1)
    opt.tell(start, [1.0])
    return opt, start[0]


@pytest.mark.parametrize("name", ["shc", "sa"])
def test_a_climber_takes_a_better_or_equally_good_mutant_and_refuses_a_worse_one(name):
    opt, start = climber(name, t_init=1e-9, t_final=1e-9) if name == "sa" else climber(name)
    worse = opt.ask(1)
    opt.tell(worse, [0.5])
    assert np.array_equal(opt.current, start) and opt.current_fitness == 1.0
    tie = opt.ask(1)
    opt.tell(tie, [1.0])  # the paper's climbers accept an equal one: plateaus are crossed
    assert np.array_equal(opt.current, tie[0])
    better = opt.ask(1)
    opt.tell(better, [2.0])
    assert np.array_equal(opt.current, better[0]) and opt.current_fitness == 2.0


def test_a_batch_is_told_in_order_each_mutant_against_the_controller_current_then():
    opt, start = climber("shc", batch_size=3)
    batch = opt.ask(3)
    assert all(not np.array_equal(b, start) for b in batch), "three mutants of the start"
    opt.tell(batch, [3.0, 2.0, 3.0])  # the second loses to the first, the third ties it
    assert np.array_equal(opt.current, batch[2]) and opt.current_fitness == 3.0
    assert np.array_equal(opt.best_x, batch[0]), "the best so far is the first of the best"


@pytest.mark.parametrize("u, kept", [(0.60, True), (0.61, False)])
def test_annealing_keeps_a_worse_mutant_with_probability_exp_minus_loss_over_temperature(u, kept):
    opt, start = climber("sa")
    opt.temperature = 0.02
    opt.rng = FixedDraw(u)  # exp(-0.01 / 0.02) = 0.6065: a draw of 0.60 keeps, 0.61 does not
    assert bool(opt.accept(0.99, 1.0)) is kept
    assert opt.accept(1.0, 1.0) and opt.accept(1.5, 1.0), "never a draw for an equal or better one"


def test_annealing_cools_geometrically_from_t_init_to_t_final_over_the_budget():
    opt = optimizers.make("sa", BOX, seed=0, budget=11, t_init=0.02, t_final=2e-4)
    temperatures = [opt.temperature]
    for _ in range(10):
        opt.tell(opt.ask(1), [0.0])
        temperatures.append(opt.temperature)
    assert temperatures[0] == 0.02 and temperatures[-1] == pytest.approx(2e-4, rel=1e-12)
    ratios = np.array(temperatures[1:]) / np.array(temperatures[:-1])
    assert np.allclose(ratios, 0.01 ** 0.1, rtol=1e-12), "one cooling factor per evaluation"
    unbudgeted = optimizers.make("sa", BOX, seed=0, t_init=0.02, t_final=2e-4, anneal_evaluations=5)
    assert unbudgeted.cooling == pytest.approx(0.01 ** 0.25, rel=1e-12)


def population_of(name: str, fitness: list[float], **hp):
    """A population climber told ``fitness`` for its initial controllers."""
    opt = optimizers.make(name, BOX, seed=0, **hp)
    start = opt.ask(len(fitness))
    opt.tell(start, fitness)
    return opt, start


def test_the_population_keeps_the_best_initial_controllers_ranked_best_first():
    opt, start = population_of("sphc", [0.3, 0.9, 0.1, 0.9, 0.5], initial=5, population=3)
    ranked = [entry[2] for entry in opt.ranked]
    assert [-entry[0] for entry in opt.ranked] == [0.9, 0.9, 0.5], "the best three; the rest deleted"
    assert np.array_equal(ranked[0], start[1]) and np.array_equal(ranked[1], start[3]), "ties: earlier first"
    assert np.array_equal(ranked[2], start[4])


def test_a_mutant_is_inserted_by_rank_and_the_lowest_ranked_is_deleted():
    opt, start = population_of("sphc", [0.3, 0.9, 0.5], initial=3, population=3)
    mutant = opt.ask(1)
    opt.tell(mutant, [0.6])
    assert [-entry[0] for entry in opt.ranked] == [0.9, 0.6, 0.5]
    assert np.array_equal(opt.ranked[1][2], mutant[0])
    worst = opt.ask(1)
    opt.tell(worst, [0.0])  # worse than all: inserted last, so it is the one deleted
    assert [-entry[0] for entry in opt.ranked] == [0.9, 0.6, 0.5]


@pytest.mark.parametrize("name, expected", [("sphc", [3 / 6, 2 / 6, 1 / 6]), ("sphc-random", [1 / 3, 1 / 3, 1 / 3])])
def test_selection_is_by_linear_rank_or_uniform(name, expected):
    hp = {"initial": 3, "population": 3} if name == "sphc" else {"population": 3}
    opt, _ = population_of(name, [0.1, 0.9, 0.5], **hp)
    ranked = [entry[2] for entry in opt.ranked]
    draws = 12_000
    counts = np.zeros(3)
    for _ in range(draws):
        chosen, _ = opt._select()
        counts[next(k for k, x in enumerate(ranked) if x is chosen)] += 1
    # the best is `population` times likelier than the worst under rank selection (Figure 2)
    assert np.allclose(counts / draws, expected, atol=0.015), counts / draws


def test_random_search_returns_the_best_controller_it_was_told():
    opt = optimizers.make("random", BOX, seed=0)
    first, second = opt.ask(4), opt.ask(4)
    opt.tell(first, [0.1, 0.7, 0.2, 0.7])
    opt.tell(second, [0.3, 0.6, 0.7, -1.0])
    assert opt.best_fitness == 0.7 and np.array_equal(opt.best_x, first[1]), "the first of equally good ones"
    assert not np.array_equal(first, second), "fresh controllers each time"


def test_cmaes_climbs_towards_the_maximum_of_what_it_is_told():
    target = np.array([0.5, -0.25, 0.1])
    opt = optimizers.make("cmaes", BOX, seed=0)
    for _ in range(40):
        x = opt.ask(opt.batch_size)
        opt.tell(x, -((x - target) ** 2).sum(axis=1))
    assert np.abs(opt.best_x - target).max() < 0.05, opt.best_x
    assert opt.best_fitness > -1e-3
