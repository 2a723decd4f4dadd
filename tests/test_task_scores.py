"""What every task scores, on motions made by hand: a known motion, a known fitness.

The motions are trajectories written here (a cube lifted, rolled or slid; a root moved and turned),
not simulated, so each expected number follows from the task's documented formula."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bsr_gym.sim.mass_spring import MassSpringTrajectory
from bsr_gym.sim.rods import ArticulatedTrajectory
from bsr_gym.tasks import TASKS, make_task
from bsr_gym.tasks.articulated import Turn, motion_terms
from bsr_gym.tasks.mass_spring import Crawl, Jump, Shuffle, Tumble

SIDE, RADIUS = 0.2, 0.01
CUBE = np.array([[x, y, z] for x in (0.0, SIDE) for y in (0.0, SIDE) for z in (0.0, SIDE)]) + (0.0, 0.0, RADIUS)


def cube_motion(frames: list[np.ndarray]) -> MassSpringTrajectory:
    return MassSpringTrajectory(np.array(frames), np.ones(8), 1 / 240, False)


def test_jump_scores_the_lowest_masss_peak_clearance_plus_a_tenth_of_the_rise():
    frames = [CUBE + (0, 0, h) for h in (0.0, 0.1, 0.3, 0.2, 0.0)]
    fitness, terms = Jump(RADIUS).score(cube_motion(frames))
    assert terms["clearance"] == pytest.approx(0.3) and terms["com_rise"] == pytest.approx(0.3)
    assert fitness == pytest.approx(0.3 + 0.1 * 0.3)
    tilted = [CUBE, CUBE + np.where(np.arange(8)[:, None] % 2 == 1, (0, 0, 0.1), 0.0)]  # the top lifted, feet down
    fitness, terms = Jump(RADIUS).score(cube_motion(tilted))
    assert terms["clearance"] == pytest.approx(0.0) and fitness == pytest.approx(0.1 * 0.05), "straining, not jumping"


def rolled(angle: float, about_x: float) -> np.ndarray:
    """The cube turned by ``angle`` about the ground edge along y at x = ``about_x`` (rolling towards +x)."""
    pivot = np.array([about_x, 0.0, RADIUS])
    return Rotation.from_rotvec([0.0, angle, 0.0]).apply(CUBE - pivot) + pivot


def test_tumble_pays_distance_made_by_rolling_and_nothing_for_sliding():
    roll = [rolled(a, SIDE) for a in np.linspace(0, np.pi / 2, 31)]
    fitness, terms = Tumble(CUBE, SIDE).score(cube_motion(roll))
    assert terms["distance"] == pytest.approx(SIDE) and terms["roll"] == pytest.approx(np.pi / 2)
    assert terms["rolling_factor"] == pytest.approx(1.0) and fitness == pytest.approx(SIDE)
    slide = [CUBE + (d, 0, 0) for d in np.linspace(0, SIDE, 31)]
    assert Tumble(CUBE, SIDE).score(cube_motion(slide))[0] == pytest.approx(0.0)
    backwards = [rolled(-a, 0.0) for a in np.linspace(0, np.pi / 2, 31)]  # rolls towards -x: still travel by rolling
    assert Tumble(CUBE, SIDE).score(cube_motion(backwards))[0] == pytest.approx(SIDE)
    half = [rolled(a, SIDE) + (d, 0, 0) for a, d in zip(np.linspace(0, np.pi / 4, 31), np.linspace(0, 0.3, 31))]
    fitness, terms = Tumble(CUBE, SIDE).score(cube_motion(half))  # rolled a quarter turn, slid the rest
    assert fitness == pytest.approx(terms["distance"] * terms["roll"] / (np.pi / 2 * terms["distance"] / SIDE))


def test_shuffle_and_crawl_count_travel_only_until_the_body_tips_past_30_degrees():
    upright = [CUBE + (0.4 * k / 10, 0.3 * k / 10, 0) for k in range(11)]
    tipped = [rolled(a, SIDE + 0.4) + (0, 0.3, 0) for a in np.radians([20, 40, 60])]  # past 30 at the second
    frames = upright + tipped
    fitness, terms = Shuffle(CUBE).score(cube_motion(frames))
    first_over = 12  # 40 degrees
    assert fitness == pytest.approx(np.hypot(*(frames[first_over].mean(0) - frames[0].mean(0))[:2]))
    assert terms["max_tilt_deg"] == pytest.approx(60) and terms["upright_seconds"] == pytest.approx(first_over / 240)
    fitness, terms = Crawl(CUBE).score(cube_motion(upright))
    assert (terms["forward"], terms["sideways"]) == pytest.approx((0.4, 0.3)) and fitness == pytest.approx(0.4 - 0.15)
    left = [CUBE + (0.4 * k / 10, -0.3 * k / 10, 0) for k in range(11)]
    assert Crawl(CUBE).score(cube_motion(left))[0] == pytest.approx(0.4 - 0.15), "drift either side costs the same"


def root_motion(xy: list[tuple[float, float]], yaw_deg: list[float], fell: bool = False) -> ArticulatedTrajectory:
    """A figure whose centre of mass goes through ``xy`` while its root turns through ``yaw_deg``."""
    n = len(xy)
    com = np.column_stack([np.array(xy, float), np.full(n, 0.5)])
    orientation = Rotation.from_euler("z", np.array(yaw_deg, float)[:, None], degrees=True).as_quat()
    return ArticulatedTrajectory(np.arange(n) * 0.5, com, com.copy(), orientation, n, fell, False, None)


def test_motion_terms_are_taken_along_and_across_the_heading_at_the_start():
    facing_y = root_motion([(0, 0), (0.2, 1.0), (0.3, 2.0)], [90, 90, 135])
    terms = motion_terms(facing_y)
    assert terms["forward"] == pytest.approx(2.0) and terms["sideways"] == pytest.approx(0.3)
    assert terms["turn_deg"] == pytest.approx(45.0) and terms["seconds"] == pytest.approx(1.0)
    wrapped = motion_terms(root_motion([(0, 0)] * 3, [170, -170, -150]))  # across +-180: a 40 degree turn left
    assert wrapped["turn_deg"] == pytest.approx(40.0)


def articulated_fitness(task: str, motion: ArticulatedTrajectory, **options) -> float:
    return make_task(task, options).score(motion)[0]


def test_walk_and_bound_pay_forward_travel_less_drift_and_falls_as_registered():
    straight = root_motion([(0, 0), (1.0, 0.2)], [0, 0])
    assert articulated_fitness("walk", straight) == pytest.approx(1.0 - 0.5 * 0.2)
    assert articulated_fitness("walk", root_motion([(0, 0), (1.0, 0.2)], [0, 0], fell=True)) == pytest.approx(-0.1 - 1.0 + 1.0)
    assert articulated_fitness("bound", straight) == pytest.approx(1.0), "a bound pays no drift"
    assert articulated_fitness("bound", root_motion([(0, 0), (1.0, 0.2)], [0, 0], fell=True)) == pytest.approx(1.0)


def test_the_biped_walk_forfeits_its_distance_on_a_fall_and_pays_time_steps_and_straightness():
    task = make_task("biped_walk")
    terms = {"forward": 1.2, "sideways": 0.1, "turn_deg": 30.0, "min_up": 0.9, "fell": 0.0, "seconds": 4.0,
             "forward_steps": 6.0}
    expected = 1.2 - 0.5 * np.radians(30.0) + 1.0 * 4.0 + 0.5 * 6.0
    assert task.fitness_of(terms)[0] == pytest.approx(expected)
    fallen = {**terms, "fell": 1.0, "seconds": 2.0}
    assert task.fitness_of(fallen)[0] == pytest.approx(0.0 - 0.5 * np.radians(30.0) - 1.0 + 2.0 + 3.0)


@pytest.mark.parametrize("target, yaw, expected", [(90.0, 90.0, 1.0), (90.0, 60.0, 1 - 30 / 90), (90.0, 120.0, 1 - 30 / 90),
                                                   (90.0, 0.0, 0.0), (90.0, -60.0, 1 - 150 / 90), (-90.0, -90.0, 1.0),
                                                   (-90.0, 90.0, -1.0), (45.0, 30.0, 1 - 15 / 45)])
def test_a_turn_scores_how_close_it_ends_to_its_target_on_the_targets_side(target, yaw, expected):
    motion = root_motion([(0, 0), (0.1, 0.0), (0.1, 0.1)], [0.0, yaw / 2, yaw])
    assert Turn(target_deg=target).score(motion)[0] == pytest.approx(expected)
    assert Turn(target_deg=target).score(root_motion([(0, 0)] * 3, [0.0, yaw / 2, yaw], fell=True))[0] == \
        pytest.approx(expected - 1.0)


def test_the_turn_bar_is_measured_against_the_tasks_own_target():
    import gymnasium as gym

    from bsr_gym.metrics import measured

    env = gym.make("BSR/RexTurn-v0", task_options={"target_deg": -45.0}).unwrapped
    info = {"forward": 0.0, "sideways": 0.0, "turn_deg": -40.0, "min_up": 1.0, "fell": 0.0, "seconds": 4.0}
    poses = [((0.0, 0.0, 0.3), (0.0, 0.0, 0.0, 1.0), np.zeros(len(env.character.angle_limits)))] * 3
    trajectory = ArticulatedTrajectory(np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)), np.tile([0, 0, 0, 1.0], (3, 1)),
                                       3, False, False, None, poses=poses)
    env.record_poses = 2
    assert measured(info, env, trajectory)["turn_error_deg"] == pytest.approx(5.0)


def test_every_registered_task_is_scored_by_a_test_here():
    assert set(TASKS) == {"bound", "walk", "turn", "biped_walk", "jump", "tumble", "shuffle", "crawl"}, \
        "a new task needs a hand-checked score in this file"
