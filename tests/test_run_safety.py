"""Run folders that nothing corrupts: early kills, garbled checkpoints, two owners, orphaned workers,
optimizers that cannot be pickled. Each test breaks a real process or a real file."""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from bsr_gym import optimizers
from bsr_gym.optimizers.base import Optimizer

from . import cli_process

JUMP = "BSR/MrJelloJump-v0"
CHEAP = {"n_steps": 120}


def train(out, budget=60, every=20, workers=1, extra=()):
    return [sys.executable, "-m", "bsr_gym.cli", "train", JUMP, "--optimizer", "sa", "--budget", str(budget),
            "--seed", "3", "--workers", str(workers), "--out", str(out), "--checkpoint-every", str(every), "--quiet",
            "--no-media", "--env-kwarg", "n_steps=120", *extra]


def run(command, **kwargs):
    """The command in a process of its own; ``bsr-gym`` in the environment it was given forks from one
    that has done the imports (tests/cli_process.py)."""
    if command[:3] == [sys.executable, "-m", "bsr_gym.cli"] and "env" not in kwargs:
        return cli_process.bsr_gym(*command[3:], timeout=600, **kwargs)
    return subprocess.run(command, capture_output=True, text=True, timeout=600, **kwargs)


def wait_for_rows(folder: Path, rows: int, process, timeout: float = 120.0) -> None:
    deadline = time.time() + timeout
    history = folder / "history.csv"
    while time.time() < deadline and process.poll() is None:
        if history.exists() and len(history.read_text().splitlines()) > rows:
            return
        time.sleep(0.05)
    raise AssertionError(f"no {rows} history rows in {timeout} s")


def test_killed_before_its_first_checkpoint_the_run_resumes_from_the_start(tmp_path):
    reference = optimizers.optimize(JUMP, "sa", budget=60, seed=3, workers=1, env_kwargs=CHEAP)
    out = tmp_path / "run"
    process = subprocess.Popen(train(out, every=1000), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_for_rows(out, 5, process)
    process.kill()
    process.wait()
    assert not (out / "checkpoint.npz").exists()
    again = run(train(out, every=1000))
    assert again.returncode == 2 and "--resume" in again.stderr  # says how to go on
    resumed = run(train(out, every=1000, extra=["--resume"]))
    assert resumed.returncode == 0, resumed.stderr
    history = optimizers.load_history(out)
    np.testing.assert_array_equal(history["fitness"], reference.history["fitness"])
    np.testing.assert_array_equal(history["index"], np.arange(60))


def test_a_garbled_checkpoint_is_refused_in_one_line(tmp_path):
    out = tmp_path / "run"
    assert run(train(out, budget=40)).returncode == 0
    raw = bytearray((out / "checkpoint.npz").read_bytes())
    middle = len(raw) // 2
    raw[middle:middle + 256] = bytes(b ^ 0x5A for b in raw[middle:middle + 256])
    (out / "checkpoint.npz").write_bytes(bytes(raw))
    before = (out / "history.csv").read_text()
    resumed = run(train(out, budget=40, extra=["--resume"]))
    assert resumed.returncode == 2 and "damaged" in resumed.stderr and "Traceback" not in resumed.stderr
    assert len(resumed.stderr.strip().splitlines()) == 1
    assert (out / "history.csv").read_text() == before  # nothing written


def test_a_resume_refused_in_python_frees_the_folder_for_the_next_try(tmp_path):
    """In a notebook the last error keeps its frames alive; the folder must not stay locked by them."""
    out = tmp_path / "run"
    optimizers.optimize(JUMP, "sa", budget=40, seed=3, workers=1, env_kwargs=CHEAP, out=out, checkpoint_every=20)
    (out / "checkpoint.npz").write_bytes(b"garbled")
    (out / "status.json").unlink()  # unfinished, as if killed
    kept = []
    for _ in range(2):  # the same answer twice, not "in use by process ..." the second time
        with pytest.raises(ValueError, match="checkpoint") as caught:
            optimizers.optimize(JUMP, "sa", budget=40, seed=3, workers=1, env_kwargs=CHEAP, out=out, resume=True)
        assert "in use" not in str(caught.value)
        kept.append(caught)


def test_two_processes_cannot_own_one_folder(tmp_path):
    out = tmp_path / "run"
    first = subprocess.Popen(train(out, budget=400), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for_rows(out, 2, first)
    first.send_signal(signal.SIGSTOP)  # the owner holds the folder however long the second takes to start
    try:
        second = run(train(out, budget=400, extra=["--resume"]))
        assert second.returncode == 2 and "in use by process" in second.stderr, second.stderr
    finally:  # failing too, no stopped process is left behind
        first.kill()
        first.wait()
    # the owner died without unlocking: the kernel dropped its lock, so the folder resumes at once
    resumed = run(train(out, budget=400, extra=["--resume"]))
    assert resumed.returncode == 0, resumed.stderr
    history = optimizers.load_history(out)
    np.testing.assert_array_equal(history["index"], np.arange(400))


def _children(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry))
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _bench_opt_started(tmp_path: Path) -> subprocess.Popen:
    """bsr-gym bench-opt with two cell workers, once both are inside a cell."""
    suite = tmp_path / "suite.toml"
    suite.write_text('format = "bsr-bench/v1"\nname = "slow"\nversion = 1\nseeds = [0, 1, 2, 3]\n\n[[tasks]]\n'
                     'name = "jump"\nenv = "BSR/MrJelloJump-v0"\nbudget = 5000\ntargets = [0.1]\n')
    out = tmp_path / "bench"
    parent = subprocess.Popen([sys.executable, "-m", "bsr_gym.cli", "bench-opt", "--suite", str(suite), "--optimizer",
                               "random", "--workers", "2", "--out", str(out), "--quiet"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for seed in (0, 1):
        wait_for_rows(out / "runs" / "jump" / "random" / f"seed-{seed}", 4, parent)
    return parent


def _train_started(tmp_path: Path) -> subprocess.Popen:
    """bsr-gym train with two evaluation workers, once they have evaluated."""
    out = tmp_path / "run"
    parent = subprocess.Popen(train(out, budget=5000, workers=2, extra=["--hp", "batch_size=8"]),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_for_rows(out, 16, parent)
    return parent


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process table from /proc")
@pytest.mark.parametrize("started", [_train_started, _bench_opt_started], ids=["train", "bench-opt"])
def test_workers_end_when_their_parent_is_killed(tmp_path, started):
    """Every command that starts worker processes: its parent killed alone (SIGKILL: it cannot say
    so), the workers go too, and no cell or run is left locked by a process still at work."""
    parent = started(tmp_path)
    children = _children(parent.pid)
    assert len(children) >= 2  # the workers (and multiprocessing's resource tracker)
    parent.kill()
    parent.wait()
    deadline = time.time() + 20
    while time.time() < deadline and any(_alive(c) for c in children):
        time.sleep(0.2)
    left = [c for c in children if _alive(c)]
    for pid in left:  # failing, the test leaves no process at work behind it
        os.kill(pid, signal.SIGKILL)
    assert not left


class Unpicklable(Optimizer):
    """A random search holding a lock, as some plug-ins hold handles whose state is not data."""

    name = "unpicklable-test"

    def __init__(self, problem, seed=0, budget=None) -> None:
        super().__init__(problem, seed, budget)
        self.guard = threading.Lock()

    def ask(self, n):
        with self.guard:
            return self.random(n)

    def update(self, x, fitness, infos):
        pass


def test_an_optimizer_whose_state_is_not_data_keeps_its_history_and_says_it_cannot_resume(tmp_path):
    out = tmp_path / "run"
    with pytest.warns(RuntimeWarning, match="cannot be resumed"):
        result = optimizers.optimize(JUMP, Unpicklable(optimizers.make("random", _genome()).genome), budget=30,
                                     workers=1, env_kwargs=CHEAP, out=out, checkpoint_every=10)
    assert len(optimizers.load_history(out)) == 30
    assert json.loads((out / "best.json").read_text())["fitness"] == result.best_fitness
    assert json.loads((out / "status.json").read_text()) == {"done": 30, "steps": 3600, "retried": 0,
                                                             "finished": True, "resumable": False}
    with pytest.raises(ValueError, match="cannot be resumed"):
        optimizers.optimize(JUMP, "unpicklable-test", budget=30, workers=1, env_kwargs=CHEAP, out=out, resume=True)


def _genome():
    import gymnasium as gym

    return gym.make(JUMP, **CHEAP).unwrapped.genome


@pytest.mark.parametrize("args, says", [
    (["--env-kwarg", "foo=1"], "foo"),
    (["--hp", "creep=-3"], "creep"),
    (["--workers", "0"], "workers must be >= 1"),
])
def test_a_bad_start_is_one_line_and_leaves_no_folder(tmp_path, args, says):
    out = tmp_path / "run"
    result = run(train(out, extra=args))
    assert result.returncode == 2 and says in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_a_run_never_writes_into_a_folder_that_is_not_its_own(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "best.json").write_text("my own notes")
    result = run(train(mine))
    assert result.returncode == 2 and "not an empty folder" in result.stderr
    assert sorted(p.name for p in mine.iterdir()) == ["best.json"] and (mine / "best.json").read_text() == "my own notes"
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    result = run(train(blocker / "run"))  # an OSError (not a directory), not a traceback
    assert result.returncode == 2 and "Traceback" not in result.stderr


def test_a_full_disk_at_the_first_checkpoint_leaves_a_folder_that_resumes(tmp_path, monkeypatch):
    import errno

    import bsr_gym.optimizers.run_folder as run_folder

    reference = optimizers.optimize(JUMP, "sa", budget=30, seed=3, workers=1, env_kwargs=CHEAP)
    out = tmp_path / "run"
    real_fsync = os.fsync

    def full(fd):  # the disk fills while the first checkpoint is written
        if any(p.name.endswith(".npz.tmp") for p in out.iterdir()):
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(run_folder.os, "fsync", full)
    with pytest.raises(OSError, match="No space left"):
        optimizers.optimize(JUMP, "sa", budget=30, seed=3, workers=1, env_kwargs=CHEAP, out=out, checkpoint_every=10)
    monkeypatch.setattr(run_folder.os, "fsync", real_fsync)
    assert not list(out.glob("*.tmp")) and not (out / "checkpoint.npz").exists()
    resumed = optimizers.optimize(JUMP, "sa", budget=30, seed=3, workers=1, env_kwargs=CHEAP, out=out, resume=True)
    np.testing.assert_array_equal(resumed.history["fitness"], reference.history["fitness"])
    np.testing.assert_array_equal(optimizers.load_history(out)["fitness"], reference.history["fitness"])


@pytest.mark.parametrize("env_id, agent", [("BSR/MrJelloJumpControl-v0", "ppo"), (JUMP, "ppo")])
def test_an_sb3_agent_writes_nothing_outside_its_run_folder(tmp_path, env_id, agent):
    """Not in the temp dir (SB3's default logger made a folder there at every learn(), 811 on this
    machine), not in the working directory: per step on a twin, and on the one-step env."""
    temp, cwd = tmp_path / "temp", tmp_path / "cwd"
    temp.mkdir()
    cwd.mkdir()
    budget = ["--steps", "1340", "--hp", "n_steps=64"] if "Control" in env_id else ["--budget", "40"]
    result = run([sys.executable, "-m", "bsr_gym.cli", "train", env_id, "--optimizer", agent, *budget, "--seed", "0",
                  "--out", str(tmp_path / "run"), "--quiet", "--no-media"],
                 cwd=cwd, env={**{k: v for k, v in os.environ.items() if k != "SB3_LOGDIR"}, "TMPDIR": str(temp)})  # SB3's own default
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "run" / "history.csv").is_file()
    # torch's per-user compile cache (made by torch.optim, one folder reused by every run) is torch's own
    made = [path.name for path in temp.iterdir() if not path.name.startswith("torchinductor_")]
    assert made == [] and list(cwd.iterdir()) == []
