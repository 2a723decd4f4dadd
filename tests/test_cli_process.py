"""The tests' forked command line (tests/cli_process.py) gives what a fresh ``python -m bsr_gym.cli``
gives: the same exit status, stdout and stderr, in the working directory and environment asked for."""
import subprocess
import sys

import pytest

from . import cli_process


@pytest.mark.parametrize("args", [["list"], ["train", "BSR/Nope-v0"], ["frobnicate"], ["replay", "no-such-run", "--no-video"]])
def test_a_forked_command_says_what_a_fresh_process_says(args, tmp_path):
    forked = cli_process.bsr_gym(*args, cwd=tmp_path)
    fresh = subprocess.run([sys.executable, "-m", "bsr_gym.cli", *args], capture_output=True, text=True, cwd=tmp_path)
    assert (forked.returncode, forked.stdout, forked.stderr) == (fresh.returncode, fresh.stdout, fresh.stderr)


def test_a_forked_command_runs_where_and_with_what_it_was_given(tmp_path):
    out = tmp_path / "run"
    done = cli_process.bsr_gym("train", "BSR/MrJelloJump-v0", "--budget", "2", "--workers", "1", "--env-kwarg",
                               "backend=numba", "--out", "run", "--quiet", "--no-media", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (out / "history.csv").is_file()  # written relative to the cwd asked for
    with pytest.raises(subprocess.CalledProcessError):
        cli_process.bsr_gym("train", "BSR/Nope-v0", check=True)
    with pytest.raises(ValueError, match="PYTHONPATH"):
        cli_process.bsr_gym("list", env={"PYTHONPATH": str(tmp_path)})
