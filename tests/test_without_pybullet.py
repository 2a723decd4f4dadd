"""On Python 3.12, where PyBullet has no wheel, the package installs without it and works on MuJoCo
(rod figures, a URDF robot of one's own) and numba (lattices); what needs PyBullet says so in one line.

Builds a fresh virtual environment with this machine's Python 3.12 (pyenv's, or python3.12 on
the PATH) and installs a wheel of this checkout with its own dependencies only (about 15 s with
pip's cache, a few minutes without); skipped, saying why, where there is no Python 3.12.
"""
import glob
import os
import re
import shutil
import sys
import subprocess
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _python_3_12() -> str | None:
    """A Python 3.12 that runs (a pyenv shim on the PATH may name a version it does not activate)."""
    candidates = sorted(glob.glob(os.path.expanduser("~/.pyenv/versions/3.12*/bin/python3.12")))
    for python in [*reversed(candidates), shutil.which("python3.12")]:
        if python and subprocess.run([python, "-c", "import venv"], capture_output=True).returncode == 0:
            return python
    return None


PYTHON_3_12 = _python_3_12()

SCRIPT = textwrap.dedent("""
    import numpy as np, gymnasium as gym
    import bsr_gym
    from bsr_gym.engines import HAS_PYBULLET, MissingEngine
    assert not HAS_PYBULLET
    from gymnasium.utils.env_checker import check_env
    for env_id in ("BSR/RexWalk-v0", "BSR/CujoBound-v0", "BSR/RexTurn-v0", "BSR/BobBiped-v0", "BSR/MrJelloJump-v0"):
        env = gym.make(env_id)
        check_env(env.unwrapped, skip_render_check=True)
        env.reset(seed=0)
        x = np.random.default_rng(0).uniform(-1, 1, env.action_space.shape)
        _, fitness, _, _, info = env.step(x)
        assert np.isfinite(fitness)
        fitnesses, _ = env.unwrapped.step_batch(np.stack([x, x]))
        assert (fitnesses == fitness).all(), (env_id, fitnesses, fitness)
        print(env_id, getattr(env.unwrapped, "backend", None), round(float(fitness), 4))
    twin = gym.make("BSR/RexWalkControl-v0")
    twin.reset(seed=0)
    assert np.isfinite(twin.step(twin.action_space.sample())[1])
    robot = gym.make("BSR/A1Walk-v0", character="own_robot/a1.json")  # a URDF beside its character file
    assert robot.unwrapped.backend == "mujoco"
    robot.reset(seed=0)
    assert np.isfinite(robot.step(np.zeros(robot.action_space.shape))[1])
    print("own URDF robot on", robot.unwrapped.backend)
    for make in (lambda: gym.make("BSR/A1Walk-v0"), lambda: gym.make("BSR/RexWalk-v0", backend="pybullet")):
        try:
            make()
        except MissingEngine as error:
            assert "needs PyBullet, which is not installed" in str(error), error
        else:
            raise AssertionError("a PyBullet-only env was made without PyBullet")
    print("ok")
""")


@pytest.mark.long
@pytest.mark.skipif(PYTHON_3_12 is None, reason="no Python 3.12 on this machine (pyenv or python3.12 on the PATH)")
def test_python_3_12_installs_and_runs_without_pybullet(tmp_path):
    venv = tmp_path / "venv"
    # no pip of its own (ensurepip took 4 s): this interpreter's pip installs into it
    subprocess.run([PYTHON_3_12, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    # --no-compile: byte-compiling every installed module (scipy, numba, ...) was half the install's time
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-compile",
                              "--disable-pip-version-check", str(_wheel(tmp_path))], capture_output=True, text=True)
    assert install.returncode == 0, install.stderr[-3000:]
    assert subprocess.run([str(python), "-c", "import pybullet"], capture_output=True).returncode != 0
    # the first run byte-compiles what it imports into the new venv (pip did not), the next ones read it
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONDONTWRITEBYTECODE")}
    _own_robot(tmp_path / "own_robot")
    run = subprocess.run([str(python), "-c", SCRIPT], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert run.returncode == 0 and run.stdout.endswith("ok\n"), run.stdout + run.stderr[-3000:]
    assert "BSR/RexWalk-v0 mujoco" in run.stdout and "BSR/MrJelloJump-v0 numba" in run.stdout
    assert "own URDF robot on mujoco" in run.stdout
    cli = venv / "bin" / "bsr-gym"
    train = subprocess.run([str(cli), "train", "BSR/RexWalk-v0", "--optimizer", "cmaes", "--budget", "20", "--workers",
                            "2", "--out", str(tmp_path / "run"), "--quiet"], capture_output=True, text=True, cwd=tmp_path,
                           env=env)
    assert train.returncode == 0, train.stdout + train.stderr
    # which engine runs the figure, said once, in one line, whatever the workers
    assert train.stderr.count("bsr-gym: warning: PyBullet is not installed: the rod figures run on MuJoCo") == 1
    assert run.stderr.count("EngineWarning: PyBullet is not installed: the rod figures run on MuJoCo") == 1
    assert "(no plot or GIF: No module named 'matplotlib'" in train.stdout  # no viz extra: it says so, and the run stands
    assert (tmp_path / "run" / "best.json").exists()
    replay = subprocess.run([str(cli), "replay", "rex-walk", "--pretrained", "--no-video"], capture_output=True,
                            text=True, cwd=tmp_path, env=env)
    # found on PyBullet: said first, in one line, and its variant searched on MuJoCo plays to its own record
    said, played = replay.stdout.splitlines()[:2]
    assert replay.returncode == 0 and "rex-walk: it was found on pybullet, which is not installed here; playing " \
        "rex-walk-mujoco" in said, replay.stdout + replay.stderr
    fitness, recorded = re.search(r"rex-walk-mujoco on BSR/RexWalk-v0: fitness ([\d.]+) \(recorded ([\d.]+)\)",
                                  played).groups()
    assert fitness == recorded
    replay = subprocess.run([str(cli), "replay", "a1-walk", "--pretrained", "--no-video"],
                            capture_output=True, text=True, cwd=tmp_path, env=env)
    assert replay.returncode == 2 and replay.stderr.count("\n") == 1 and "needs PyBullet" in replay.stderr, replay.stderr


def _wheel(folder: Path) -> Path:
    """This checkout as a wheel, as a user installs a release; built from a copy, since a build
    writes build/ and an .egg-info beside the sources it reads."""
    source = folder / "source"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".git", ".venv", "build", "*.egg-info", "__pycache__",
                                                                 ".pytest_cache", "_build", "runs"))
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--disable-pip-version-check",
                            "-w", str(folder / "dist"), str(source)], capture_output=True, text=True)
    assert built.returncode == 0, built.stderr[-3000:]
    return next((folder / "dist").glob("bsr_gym-*.whl"))


def _own_robot(folder: Path) -> None:
    """A1's URDF (collision shapes only: its meshes are visuals) beside a character file of its own."""
    import json

    from bsr_gym.characters import files

    pybullet_data = pytest.importorskip("pybullet_data")  # the file to copy: this interpreter's PyBullet

    folder.mkdir()
    shutil.copy(Path(pybullet_data.getDataPath()) / "a1" / "a1.urdf", folder / "a1.urdf")
    character = json.loads((Path(files.__file__).parent / "data" / "unitree_a1.json").read_text())
    (folder / "a1.json").write_text(json.dumps({**character, "name": "My A1", "urdf": "a1.urdf"}))


@pytest.mark.parametrize("command, says", [
    (["studio"], "the studio needs PyBullet (its viewer reads motions off it): pip install 'bsr-gym[pybullet]'"),
    (["replay", "rex-walk", "--pretrained", "--html", "x.html"], "the 3D viewer"),
    (["replay", "a1-walk", "--pretrained", "--no-video"],
     "the URDF robot 'a1/a1.urdf' (its files ship in pybullet_data) needs PyBullet"),
    (["train", "BSR/RexWalk-v0", "--env-kwarg", "backend=pybullet", "--budget", "2"], "a PyBullet world needs PyBullet"),
])
def test_a_pybullet_only_feature_says_so_in_one_line(tmp_path, command, says):
    """The same, on any Python: PyBullet hidden behind modules that refuse to import."""
    env = _hiding_pybullet(tmp_path)
    run = subprocess.run([sys.executable, "-m", "bsr_gym.cli", *command], capture_output=True, text=True, cwd=tmp_path,
                         env=env)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and says in run.stderr, run.stderr
    assert "Traceback" not in run.stderr


def _hiding_pybullet(folder: Path) -> dict:
    for name in ("pybullet", "pybullet_data"):
        (folder / f"{name}.py").write_text("raise ImportError('hidden for this test')\n")
    return {**os.environ, "PYTHONPATH": str(folder)}


def test_list_says_what_needs_pybullet(tmp_path):
    env = _hiding_pybullet(tmp_path)
    listing = subprocess.run([sys.executable, "-m", "bsr_gym.cli", "list"], capture_output=True, text=True, cwd=tmp_path,
                             env=env)
    assert listing.returncode == 0 and "BSR/A1Walk-v0              (needs PyBullet, not installed)" in listing.stdout


def test_every_shipped_controller_plays_as_recorded_or_says_why_first(tmp_path):
    """Without PyBullet each shipped controller plays on its engine, or its MuJoCo variant plays (to
    its own record), or a line says its fitness here is not its record, or its figure cannot be made
    (a URDF robot's files): whichever, decided before anything plays; and list marks them."""
    env = _hiding_pybullet(tmp_path)
    code = textwrap.dedent("""
        from bsr_gym import pretrained
        for name in pretrained.names():
            shipped = pretrained.load(name)
            played, note = pretrained.on_this_install(shipped)
            if shipped.unplayable() is None:
                kind = "as recorded"
            elif played is not shipped:
                assert played.unplayable() is None and note.startswith(name + ": "), (name, note)
                kind = "variant"
            elif note is not None:
                assert "not its record" in note, note
                kind = "another engine"
            else:
                assert "files ship inside PyBullet" in shipped.unplayable(), name
                kind = "cannot be made"
            print(name, kind, sep=": ")
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert run.returncode == 0, run.stderr
    kinds = dict(line.split(": ") for line in run.stdout.splitlines())
    assert kinds["rex-walk"] == "variant" and kinds["rex-walk-mujoco"] == "as recorded"
    assert kinds["jello-jump"] == "another engine" and kinds["a1-walk-mujoco"] == "cannot be made"
    listing = subprocess.run([sys.executable, "-m", "bsr_gym.cli", "list"], capture_output=True, text=True,
                             cwd=tmp_path, env=env).stdout
    assert "(*) not as recorded on this installation: " in listing and "rex-walk: it was found on pybullet" in listing
    assert not re.search(r"^rex-walk-mujoco .*\(\*\)$", listing, re.M)
