"""The controllers shipped in bsr_gym/pretrained still do what they did when they were found."""
import json
from pathlib import Path

import numpy as np
import pytest

from bsr_gym import cli, pretrained
from bsr_gym.metrics import motion_report

NAMES = pretrained.names()


def test_the_paper_s_tasks_are_all_shipped():
    assert set(NAMES) >= {"jello-jump", "jello-tumble", "jello-shuffle", "cujo-bound", "rex-walk", "rex-turn",
                          "rex-walk-again", "bob-biped", "bob-biped-time"}
    assert pretrained.for_env("BSR/BobBiped-v0").name == "bob-biped"  # the env's own kind, sensor BSR


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.long) if "robust" in n else n for n in NAMES])
def test_a_shipped_controller_reaches_its_recorded_fitness_and_bars(name):
    shipped = pretrained.load(name)
    report = motion_report(shipped.env_id, shipped.x, shipped.env_kwargs, shipped.bars)
    assert shipped.matches(report.fitness), (report.fitness, shipped.fitness)  # a physics change fails here
    assert [ok for _, ok, _, _ in report.checks] == [ok for _, ok, _, _ in shipped.checks]
    for (says, ok, value, bar), recorded in zip(report.checks, shipped.checks):
        assert value == pytest.approx(recorded[2], abs=1e-9), says
    assert all(ok for _, ok, _, _ in report.checks), report.lines()  # every shipped controller passes its bars
    assert {"optimizer", "seed", "budget", "evaluations", "seconds"} <= set(shipped.provenance)


def test_every_shipped_controller_names_the_repository_command_that_made_it():
    """Its provenance's search (and a polish, where it was polished) is a command of a script in
    the repository, with options the script has; nothing cites a file outside it."""
    import re

    root = Path(__file__).resolve().parents[1]
    for name in NAMES:
        provenance = pretrained.load(name).provenance
        commands = [provenance["search"]] + re.findall(r"\((python [^)]*)\)", provenance.get("remeasured", {}).get("polished", ""))
        assert "/tmp/" not in json.dumps(provenance), name
        for command in commands:
            words = command.split()
            assert words[0] == "python" and (root / words[1]).is_file(), (name, command)
            script = (root / words[1]).read_text()
            assert all(f'"{word}"' in script for word in words[2:] if word.startswith("--")), (name, command)


@pytest.mark.parametrize("sequence", sorted(pretrained.SEQUENCES))
def test_rex_s_sequence_starts_each_controller_where_the_last_one_ended(sequence):
    walk, turn, again = (pretrained.load(n) for n in pretrained.SEQUENCES[sequence])
    np.testing.assert_array_equal(turn.env_kwargs["prelude"][0], walk.x)
    np.testing.assert_array_equal(again.env_kwargs["prelude"][1], turn.x)
    assert turn.env_kwargs.get("backend") == walk.env_kwargs.get("backend") == again.env_kwargs.get("backend")
    assert pretrained.for_env("BSR/RexWalk-v0").name == "rex-walk"  # the engine of reference's, whatever else ships


def test_controllers_found_on_mujoco_say_so():
    for name in NAMES:
        shipped = pretrained.load(name)
        engine = shipped.env_kwargs.get("backend", "pybullet")
        assert name.endswith("-mujoco") == (engine == "mujoco"), name
        if engine == "mujoco":
            assert shipped.provenance["engine"] == "mujoco" and "--backend mujoco" in shipped.provenance["search"]


def test_unknown_names_are_refused_with_the_shipped_ones():
    with pytest.raises(ValueError, match="jello-jump"):
        pretrained.load("nobody")
    with pytest.raises(ValueError, match="shipped for"):
        pretrained.for_env("BSR/MrJelloJumpControl-v0")
    assert cli.main(["replay", "nobody", "--pretrained"]) == 2


def test_replay_pretrained_from_the_command_line(capsys, tmp_path):
    assert cli.main(["replay", "BSR/MrJelloJump-v0", "--pretrained", "--no-video"]) == 0
    out = capsys.readouterr().out
    assert f"fitness {pretrained.load('jello-jump').fitness:.4f}" in out and "[x]" in out


def test_the_replay_tolerance_still_sees_a_controller_change():
    """pretrained.REPLAY_RTOL admits other BLAS kernels' last bits, not a changed motion: a shipped
    controller with its numbers a millionth smaller moves the fitness past it (Mr. Jello's jump,
    the least sensitive: by 2e-7, 20 times the tolerance)."""
    for name in ("jello-jump", "rex-walk"):
        shipped = pretrained.load(name)
        env = shipped.make()
        env.reset(seed=0)
        moved = env.step(shipped.x * (1 - 1e-6))[1]
        assert shipped.matches(shipped.replay()[0]) and not shipped.matches(moved), (name, moved, shipped.fitness)
