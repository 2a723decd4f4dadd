"""Motion metrics: footfalls, body lengths, and the bars of the paper's results."""
import numpy as np
import pytest

from bsr_gym.metrics import Footfall, bars_of, alternating_forward_steps, body_length, footfalls, motion_report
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
    # docs/reproduction.md: a foot lands when it comes below 5 mm after rising above 2 cm
    for lift, counted in ((0.019, False), (0.021, True)):
        for landing, lands in ((0.006, False), (0.004, True)):
            heights = np.array([[0.0], [lift], [landing]])
            assert len(footfalls(heights, np.zeros((3, 1, 3)), np.arange(3.0))) == int(counted and lands)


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
