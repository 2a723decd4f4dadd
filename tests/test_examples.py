"""The numbered examples run as a user runs them, at a tiny size, and write only into --out."""
import os
import subprocess
from pathlib import Path

import pytest

from . import cli_process

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(tmp_path: Path, script: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg", "SB3_LOGDIR": str(tmp_path / "sb3-log")}  # SB3_LOGDIR: to see a stray log
    return cli_process.python(EXAMPLES / script, *args, cwd=tmp_path, timeout=300, env=env)


def test_every_numbered_example_is_tested_here():
    tested = {"01_make_and_step.py", "02_search_and_plot.py", "03_plug_in_an_optimizer.py", "04_sb3_on_a_twin.py",
              "05_a_figure_from_a_file.py", "06_replay_and_view.py"}
    assert {p.name for p in EXAMPLES.glob("[0-9]*.py")} == tested
    listed = (EXAMPLES / "README.md").read_text()
    assert all(f"`{name}`" in listed for name in tested)


def test_make_and_step_plays_a_random_and_the_shipped_jump(tmp_path):
    done = _run(tmp_path, "01_make_and_step.py")
    assert done.returncode == 0, done.stderr
    assert "Box(-1.0, 1.0, (250,)" in done.stdout and "the shipped jump: fitness 0.486 (recorded 0.486)" in done.stdout
    assert list(tmp_path.iterdir()) == []


def test_search_and_plot_writes_its_run_folder_and_curve(tmp_path):
    out = tmp_path / "run"
    done = _run(tmp_path, "02_search_and_plot.py", "--out", str(out), "--budget", "40")
    assert done.returncode == 0, done.stderr
    assert "after 40 evaluations" in done.stdout and (out / "curve.png").stat().st_size > 0
    assert {p.name for p in tmp_path.iterdir()} == {"run"} and (out / "history.csv").is_file()


def test_a_plugged_in_optimizer_races_the_built_in_ones(tmp_path):
    done = _run(tmp_path, "03_plug_in_an_optimizer.py", "--budget", "20")
    assert done.returncode == 0, done.stderr
    rows = dict(line.split(": best fitness ") for line in done.stdout.strip().splitlines())
    assert {name.strip() for name in rows} == {"example-one-plus-one", "random", "shc", "cmaes"}
    assert all(float(value) > 0 for value in rows.values())


@pytest.mark.long
def test_an_sb3_agent_learns_on_a_twin_and_its_policy_scores(tmp_path):
    pytest.importorskip("stable_baselines3")
    done = _run(tmp_path, "04_sb3_on_a_twin.py", "--steps", "64")
    assert done.returncode == 0, done.stderr
    assert "observation: (54,) action: (20,)" in done.stdout and "after 64 agent steps: return" in done.stdout
    assert list(tmp_path.iterdir()) == []


def test_a_figure_from_a_file_is_searched(tmp_path):
    out = tmp_path / "stool"
    done = _run(tmp_path, "05_a_figure_from_a_file.py", "--out", str(out), "--budget", "8")
    assert done.returncode == 0, done.stderr
    assert "Stool: 12 joint angles, a controller of 55 parameters" in done.stdout
    assert (out / "stool.json").is_file() and (out / "run" / "best.json").is_file()


def test_replay_and_view_measures_films_and_pages(tmp_path):
    out = tmp_path / "media"
    done = _run(tmp_path, "06_replay_and_view.py", "--out", str(out), "--controller", "jello-jump")
    assert done.returncode == 0, done.stderr
    assert "fitness 0.4859 (recorded 0.4859)" in done.stdout and "[x] lowest mass clears the ground" in done.stdout
    assert {p.name for p in out.iterdir()} == {"jello-jump.gif", "jello-jump.html"}


@pytest.mark.parametrize("script, args, says", [
    ("02_search_and_plot.py", ["--out", "run", "--budget", "0"], "--budget must be at least 1"),
    ("02_search_and_plot.py", ["--out", "a-file"], "is a file"),
    ("03_plug_in_an_optimizer.py", ["--budget", "-1"], "--budget must be at least 1"),
    ("04_sb3_on_a_twin.py", ["--steps", "0"], "--steps must be at least 1"),
    ("05_a_figure_from_a_file.py", ["--out", "a-file"], "is a file"),
    ("06_replay_and_view.py", ["--out", "media", "--controller", "nope"], "invalid choice: 'nope'"),
])
def test_an_example_refuses_bad_input_without_a_traceback(tmp_path, script, args, says):
    (tmp_path / "a-file").write_text("")
    done = _run(tmp_path, script, *args)
    assert done.returncode == 2 and says in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert {p.name for p in tmp_path.iterdir()} == {"a-file"}
