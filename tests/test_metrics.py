"""Motion metrics: footfalls, body lengths, and the bars of the paper's results."""
import numpy as np
import pytest

from bsr_gym.metrics import Footfall, bars_of, alternating_forward_steps, body_length, footfalls, motion_report, sliding
from bsr_gym.characters import load_character

CUJO = load_character("cujo")
REX = load_character("rex")


def test_body_length_is_head_and_body():
    assert body_length(REX) == pytest.approx(0.75)  # head tip at 0.45, rump at -0.3
    assert body_length(REX, with_tail=True) == pytest.approx(1.05)  # tail tip at -0.6
    assert body_length(CUJO) == pytest.approx(0.75) == body_length(CUJO, with_tail=True)


def test_a_footfall_needs_a_lift_and_a_landing():
    times = np.arange(8) * 0.1
    heights = np.array([[0, 0], [0.01, 0], [0.0, 0], [0.03, 0], [0.03, 0], [0.001, 0], [0, 0.05], [0, 0.0]])
    positions = np.zeros((8, 2, 3))
    events = footfalls(heights, positions, times)
    # the 1 cm wobble of foot 0 is chatter; its 3 cm lift then landing counts, as does foot 1's
    assert [(e.foot, e.time) for e in events] == [(0, pytest.approx(0.5)), (1, pytest.approx(0.7))]
    # studies/paper_reproduction/README.md: a foot lands when it comes below 5 mm after rising above 2 cm
    for lift, counted in ((0.019, False), (0.021, True)):
        for landing, lands in ((0.006, False), (0.004, True)):
            heights = np.array([[0.0], [lift], [landing]])
            assert len(footfalls(heights, np.zeros((3, 1, 3)), np.arange(3.0))) == int(counted and lands)


def test_feet_slide_only_along_the_ground():
    """A planted foot slides nothing, a foot dragged along the ground its whole path, a foot
    swung through the air nothing, and a foot landing only from the sample it is down."""
    n = 11
    x = np.linspace(0, 1, n)  # 1 m along x in 10 sample intervals
    planted = np.stack([np.zeros(n), np.zeros(n), np.zeros(n)], axis=1)
    moving = np.stack([x, np.zeros(n), np.zeros(n)], axis=1)
    positions = np.stack([planted, moving, moving, moving], axis=1)  # (n, feet, 3)
    heights = np.zeros((n, 4))
    heights[:, 2] = 0.05  # foot 2 swings through the air
    heights[:5, 3] = 0.05  # foot 3 lands at sample 5 and slides from there
    heights[:, 1] = 0.004  # foot 1 drags, just under FOOT_DOWN
    assert sliding(heights[:, :1], positions[:, :1]) == 0.0
    assert sliding(heights[:, 1:2], positions[:, 1:2]) == pytest.approx(1.0)
    assert sliding(heights[:, 2:3], positions[:, 2:3]) == 0.0
    assert sliding(heights[:, 3:], positions[:, 3:]) == pytest.approx(0.5)
    assert sliding(heights, positions) == pytest.approx(1.5)


def test_a_neural_policys_motion_is_measured_as_a_controllers():
    """motion_report measures the feet of a motion however it was driven: a BSR controller on the
    one-step env, or a policy on the policy-search env (it plays the per-step twin), and recording
    the poses changes no fitness."""
    import gymnasium as gym

    env = gym.make("BSR/RexWalkPolicy-v0", policy="linear")
    x = np.random.default_rng(0).uniform(-0.3, 0.3, env.action_space.shape)
    env.reset(seed=0)
    fitness = env.step(x)[1]
    report = motion_report("BSR/RexWalkPolicy-v0", x, {"policy": "linear"})
    assert report.fitness == fitness and report.metrics["body_length"] == pytest.approx(0.75)
    assert report.metrics["foot_slide"] > 0 and "alternating_forward_footfalls" in report.metrics
    assert report.metrics["foot_slide_per_forward"] == pytest.approx(
        report.metrics["foot_slide"] / max(report.metrics["forward"], 1e-9))


def test_alternating_forward_steps_counts_the_longest_run():
    def at(foot, x):
        return Footfall(0.0, foot, np.array([x, 0.0, 0.0]))

    start, heading = np.zeros((2, 3)), np.array([1.0, 0.0])
    walk = [at(0, 0.3), at(1, 0.6), at(0, 0.9), at(1, 1.2)]
    assert alternating_forward_steps(walk, start, heading) == 4
    hop = [at(0, 0.3), at(0, 0.6), at(0, 0.9)]  # one foot only: no alternation
    assert alternating_forward_steps(hop, start, heading) == 1
    back = [at(0, 0.3), at(1, 0.6), at(0, 0.2), at(1, 0.9), at(0, 1.0)]  # a step back breaks the run
    assert alternating_forward_steps(back, start, heading) == 2


def test_every_env_has_bars_and_a_report_checks_them():
    import bsr_gym

    for env_id in bsr_gym.ENV_SPECS:  # every task lists its bars (bsr_gym.tasks), so every env has some
        assert bars_of(env_id), env_id
    with pytest.raises(ValueError, match="unknown bar set 'hard'; valid: paper, robust"):
        bars_of("BSR/RexWalk-v0", "hard")
    report = motion_report("BSR/RexWalk-v0", np.zeros(87), {"n_steps": 200})
    assert [says for says, *_ in report.checks] == [bar.says for bar in bars_of("BSR/RexWalk-v0")]
    assert not report.passed  # the rest pose does not walk
    assert report.metrics["body_length"] == pytest.approx(0.75) and report.metrics["footfalls"] == 0  # standing
