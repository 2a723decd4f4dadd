"""The tests' forked command line (tests/cli_process.py) gives what a fresh ``python -m bsr_gym.cli``
gives: the same exit status, stdout and stderr, in the working directory and environment asked for."""
import os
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
    with pytest.raises(ValueError, match="another PYTHONPATH"):
        cli_process.bsr_gym("list", env={**os.environ, "PYTHONPATH": ""})


def test_a_pythonpath_put_before_ours_reaches_the_command_and_its_workers(tmp_path):
    """As in a fresh interpreter: its folders on sys.path before the packages' and in the
    environment its own subprocesses inherit; a folder holding a module already imported (which
    the forked command could not import afresh) is refused."""
    extra = tmp_path / "extra"
    extra.mkdir()
    (extra / "bsr_extra_probe.py").write_text("WHERE = __file__\n")
    script = tmp_path / "probe.py"
    script.write_text("import os, subprocess, sys\nimport bsr_extra_probe\nprint(bsr_extra_probe.WHERE)\n"
                      "print(subprocess.run([sys.executable, '-c', 'import bsr_extra_probe'], env=os.environ).returncode)\n")
    theirs = os.pathsep.join(filter(None, [str(extra), os.environ.get("PYTHONPATH")]))
    done = cli_process.python(script, env={**os.environ, "PYTHONPATH": theirs})
    assert done.returncode == 0 and done.stdout.split() == [str(extra / "bsr_extra_probe.py"), "0"], done.stderr
    (extra / "numpy").mkdir()
    with pytest.raises(ValueError, match="holds numpy, imported already"):
        cli_process.python(script, env={**os.environ, "PYTHONPATH": theirs})


def test_a_started_command_is_signalled_as_a_popen_is(tmp_path):
    """start(): the pid is the command's own (SIGSTOP holds it, SIGKILL ends it with -9), in a
    process group of its own when asked; one started command at a time."""
    import os
    import signal
    import time

    script = tmp_path / "count.py"
    script.write_text("import os, time\nprint(os.getpid(), os.getpgid(0), flush=True)\n"
                      "for k in range(600):\n    open('beat', 'w').write(str(k))\n    time.sleep(0.05)\n")
    started = cli_process.start(script=script, cwd=tmp_path, new_session=True)
    while not (tmp_path / "beat").exists():
        time.sleep(0.01)
    with pytest.raises(RuntimeError, match="still running"):
        cli_process.bsr_gym("list")
    started.send_signal(signal.SIGSTOP)
    time.sleep(0.2)  # a write under way when it stopped lands
    held = (tmp_path / "beat").read_text()
    time.sleep(0.3)
    assert (tmp_path / "beat").read_text() == held and started.poll() is None  # stopped, not ended
    os.killpg(started.pid, signal.SIGKILL)
    stdout, _ = started.communicate(timeout=30)
    assert started.returncode == -signal.SIGKILL
    assert stdout.split() == [str(started.pid)] * 2  # its pid and its own group's
    assert cli_process.bsr_gym("list").returncode == 0  # the server goes on
