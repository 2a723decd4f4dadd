"""What a new user trips over: each failure one clear line with exit status 2, nothing of theirs
overwritten, commands that say what they did. One test per class of fault."""
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bsr_gym import optimizers
from bsr_gym import cli

from . import cli_process

ROOT = Path(__file__).resolve().parents[1]
JUMP = "BSR/MrJelloJump-v0"
CHEAP = ["--env-kwarg", "n_steps=60"]


def bsr_gym(*args, cwd=None, timeout=300, prelude: str = ""):
    """Run the command in a process of its own (``prelude``: Python run first in a fresh interpreter,
    e.g. to hide a package)."""
    if not prelude:
        return cli_process.bsr_gym(*args, cwd=cwd, timeout=timeout)
    code = f"{prelude}\nimport sys\nfrom bsr_gym.cli import main\nsys.exit(main({list(map(str, args))!r}))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, cwd=cwd)


def one_line_error(result, says: str) -> None:
    assert result.returncode == 2, (result.returncode, result.stderr[-2000:])
    assert "Traceback" not in result.stderr and says in result.stderr, result.stderr[-2000:]
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr


@pytest.fixture(scope="module")
def agent_run(tmp_path_factory):
    """A per-step agent's run folder: best.json has no vector, and there is no checkpoint."""
    pytest.importorskip("stable_baselines3")
    out = tmp_path_factory.mktemp("agent") / "ppo"
    optimizers.optimize("BSR/MrJelloJumpControl-v0", "ppo", steps=670 * 2, seed=0, out=out, n_steps=64, batch_size=32)
    return out


@pytest.fixture(scope="module")
def jello_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("jello") / "run"
    optimizers.optimize(JUMP, "shc", budget=6, seed=0, workers=1, env_kwargs={"n_steps": 60}, out=out)
    return out


def test_replay_of_an_agent_run_plays_its_final_policy_and_what_cannot_be_done_with_one_says_so(agent_run, tmp_path):
    """``bsr-gym replay RUN`` of a per-step agent plays its final policy deterministically (the return
    its last evaluation had), with its metrics; a viewer page, another --env, a run with no final
    policy yet, pushes on a lattice, composing policies and a resume of a finished run are one line each."""
    import shutil

    said = bsr_gym("replay", agent_run, "--no-video", "--metrics")
    final = optimizers.RunFolder(agent_run).evaluations()["return"][-1]
    assert said.returncode == 0, said.stderr
    assert f"(ppo's final policy, acting deterministically) on BSR/MrJelloJumpControl-v0: return {final:.4f}" in said.stdout
    assert "  steps: 670" in said.stdout and "  diverged: 0" in said.stdout, said.stdout
    one_line_error(bsr_gym("replay", agent_run, "--html", tmp_path / "x.html"), "--gui and --html play controller vectors")
    one_line_error(bsr_gym("replay", agent_run, "--env", JUMP, "--no-video"), f"not on --env {JUMP}")
    unfinished = tmp_path / "unfinished"
    shutil.copytree(agent_run, unfinished)
    (unfinished / "policy.zip").unlink()
    one_line_error(bsr_gym("replay", unfinished, "--no-video"), "has no final policy yet")
    one_line_error(bsr_gym("robustness", agent_run), "a mass-spring lattice has none")  # Mr. Jello's twin
    one_line_error(bsr_gym("compose", agent_run, agent_run), "per-step agent")  # a policy is not a controller vector
    one_line_error(bsr_gym("train", "--resume", "--out", agent_run), "cannot resume")
    assert not (tmp_path / "x.html").exists()


def test_resume_of_something_that_is_not_a_run(tmp_path):
    one_line_error(bsr_gym("train", "--resume", "--out", tmp_path / "nothing"), "not a bsr-gym run folder")
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "config.json").write_text("{truncated")
    one_line_error(bsr_gym("train", "--resume", "--out", tmp_path / "half"), "not a readable")


@pytest.mark.parametrize("args, says", [
    (["--hp", "batch_size=-3"], "batch_size must be a positive integer"),
    (["--hp", "creep=0"], "creep"),
    (["--optimizer", "nelder-mead"], "unknown optimizer 'nelder-mead'; available:"),
    (["--steps", "1000", "--budget", "10"], "not both"),
])
def test_bad_train_options_are_one_line(args, says, tmp_path):
    one_line_error(bsr_gym("train", JUMP, *CHEAP, "--workers", "1", "--out", tmp_path / "run", *args), says)
    assert not (tmp_path / "run").exists()


def test_unknown_env_keyword_on_a_figure_names_it():
    one_line_error(bsr_gym("train", "BSR/RexWalk-v0", "--env-kwarg", "foo=1", "--workers", "1"), "foo")


def test_controller_files_of_every_form_replay_or_say_what_is_wrong(jello_run, tmp_path):
    """A vector file with --env, a file that names its env (alone or as the ``controller`` of a study
    record) without it; a broken file, one without a vector or one for another env: one line each."""
    best = json.loads((jello_run / "best.json").read_text())
    named = {"env_id": JUMP, "env_kwargs": {"n_steps": 60}, "x": best["x"]}
    files = {"vector.json": best["x"], "named.json": named, "record.json": {"method": "BSR shc", "controller": named},
             "broken.json": "{truncated", "empty.json": {"fitness": 1.0}, "nested.json": {"controller": [0.1]},
             "agent.json": {"method": "mlp ppo", "history": {"best": [0.5]}, "policy": {}}}
    for name, data in files.items():
        (tmp_path / name).write_text(data if isinstance(data, str) else json.dumps(data))
    for name in ("named.json", "record.json"):
        said = bsr_gym("replay", tmp_path / name, "--no-video")
        assert said.returncode == 0 and f"fitness {best['fitness']:.4f}" in said.stdout, said.stderr
    assert bsr_gym("replay", tmp_path / "vector.json", "--env", JUMP, "--no-video").returncode == 0
    measured = bsr_gym("replay", tmp_path / "named.json", "--no-video", "--metrics").stdout
    assert "  steps: 60" in measured and "  diverged: 0" in measured, measured  # every metric, one a line
    one_line_error(bsr_gym("replay", tmp_path / "vector.json", "--no-video"), "needs --env ENV")
    one_line_error(bsr_gym("replay", tmp_path / "broken.json", "--env", JUMP, "--no-video"), "not JSON")
    for name in ("empty.json", "nested.json"):
        one_line_error(bsr_gym("replay", tmp_path / name, "--env", JUMP, "--no-video"), 'a dict with "x"')
    one_line_error(bsr_gym("replay", tmp_path / "agent.json", "--no-video"), "a study record that holds no controller")
    one_line_error(bsr_gym("replay", tmp_path / "named.json", "--env", "BSR/RexWalk-v0", "--no-video"),
                   f"a controller for {JUMP}, not for --env BSR/RexWalk-v0")
    # the held-out pushes: articulated figures only, a neural policy's included (tests/test_scenarios.py)
    (tmp_path / "jello-policy.json").write_text(json.dumps({"env_id": "BSR/MrJelloJumpPolicy-v0",
                                                            "env_kwargs": {"policy": "linear"}, "x": [0.0] * 1536}))
    for name in ("named.json", "jello-policy.json"):
        one_line_error(bsr_gym("robustness", tmp_path / name), "a mass-spring lattice has none")


def test_a_reader_that_leaves_early_ends_the_command_quietly():
    """bsr-gym list | head -1: the pipe closes under the command, which stops without a traceback."""
    code = "import sys\nfrom bsr_gym.cli import main\nsys.exit(main(['list']))"
    command = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    command.stdout.close()  # the reader is gone before the first line: every write meets a closed pipe
    stderr = command.communicate(timeout=120)[1].decode()
    assert command.returncode == 1 and "Traceback" not in stderr and "BrokenPipe" not in stderr, stderr


def test_compose_refuses_runs_of_different_figures_before_simulating(jello_run, tmp_path):
    rex = tmp_path / "rex"
    optimizers.optimize("BSR/RexWalk-v0", "shc", budget=2, workers=1, env_kwargs={"n_steps": 30}, out=rex)
    bob = tmp_path / "bob"
    optimizers.optimize("BSR/BobBiped-v0", "shc", budget=2, workers=1, env_kwargs={"n_steps": 30}, out=bob)
    one_line_error(bsr_gym("compose", rex, bob, "--out", tmp_path / "c.gif"), "one figure, one controller kind")
    one_line_error(bsr_gym("compose", "rex-walk", "rex-turn-mujoco", "--out", tmp_path / "c.gif"),
                   "rex-turn-mujoco: rex with the time controller, backend='mujoco'")  # two engines
    one_line_error(bsr_gym("compose", jello_run, "--out", tmp_path / "c.gif"), "no prelude")
    assert not (tmp_path / "c.gif").exists()


def test_outputs_are_checked_before_anything_is_simulated_and_never_overwritten(jello_run, tmp_path):
    start = time.perf_counter()
    one_line_error(bsr_gym("replay", jello_run, "--out", tmp_path / "notes.txt"), ".gif or .mp4")
    mine = tmp_path / "motion.gif"
    mine.write_bytes(b"my own animation")
    one_line_error(bsr_gym("replay", jello_run, "--out", mine), "--overwrite")
    one_line_error(bsr_gym("compose", jello_run, "--out", mine), "--overwrite")
    assert mine.read_bytes() == b"my own animation"
    assert time.perf_counter() - start < 60
    one_line_error(bsr_gym("replay", "rex-walk", "--pretrained", "--gui"), "without --pretrained")
    done = bsr_gym("replay", jello_run, "--out", mine, "--overwrite")
    assert done.returncode == 0 and mine.read_bytes()[:3] == b"GIF"


def test_without_the_extras_each_command_names_the_extra(jello_run, tmp_path):
    hide_viz = "import sys; sys.modules['imageio'] = None; sys.modules['matplotlib'] = None"
    for args in (["replay", jello_run, "--out", tmp_path / "m.gif"], ["plot", jello_run, "--out", tmp_path],
                 ["compose", jello_run, "--out", tmp_path / "c.gif"]):
        one_line_error(bsr_gym(*args, prelude=hide_viz), "pip install 'bsr-gym[viz]'")
    hide_rl = "import sys; sys.modules['stable_baselines3'] = None"
    one_line_error(bsr_gym("train", JUMP, "--optimizer", "ppo", prelude=hide_rl), "pip install 'bsr-gym[rl]'")
    code = (f"{hide_rl}\nfrom bsr_gym import optimizers\ntry:\n    optimizers.optimize('{JUMP}', 'ppo', budget=2)\n"
            "except ValueError as error:\n    print(error)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "needs the rl extra" in out.stdout


def test_commands_say_what_they_did(jello_run, tmp_path, capsys):
    assert cli.main(["list"]) == 0
    listed = capsys.readouterr().out
    assert "bob-biped" in listed and "rex-walk-turn-walk" in listed and "shipped controller" in listed
    assert cli.main(["train", JUMP, *CHEAP, "--budget", "2", "--workers", "1", "--quiet"]) == 0
    assert "nothing was saved (no --out)" in capsys.readouterr().out
    assert cli.main(["replay", str(jello_run), "--no-video"]) == 0
    said = capsys.readouterr().out
    assert "fitness" in said and "[" in said  # the fitness and the motion checks
    help_text = subprocess.run([sys.executable, "-m", "bsr_gym.cli", "train", "--help"], capture_output=True,
                               text=True).stdout
    assert "default: 1000" in help_text


def test_ctrl_c_during_train_says_where_the_run_is_in_one_line(tmp_path):
    """As typed at a terminal: the command starts with Ctrl-C's default action, whatever the test
    runner inherited (a job started in the background of a script ignores SIGINT, and so would
    every process it starts: such a run cannot be interrupted, as nohup intends)."""
    out = tmp_path / "run"
    process = subprocess.Popen([sys.executable, "-m", "bsr_gym.cli", "train", JUMP, "--optimizer", "shc", "--budget",
                                "100000", "--workers", "2", "--out", str(out), "--quiet", "--no-media",
                                "--env-kwarg", "n_steps=60", "--hp", "batch_size=4", "--checkpoint-every", "8"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while time.time() < deadline and not (out / "checkpoint.npz").exists():
        time.sleep(0.1)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130 and "Traceback" not in stderr, stderr
    assert f"bsr-gym train --resume --out {out}" in stderr and len(stderr.strip().splitlines()) == 1


def test_a_resume_mends_a_truncated_best_json(tmp_path):
    out = tmp_path / "run"
    optimizers.optimize(JUMP, "shc", budget=20, seed=0, workers=1, env_kwargs={"n_steps": 60}, out=out,
                        checkpoint_every=10, callback=lambda opt, history: len(history) < 10)
    (out / "best.json").write_text('{"fitness": 0.1, "x": [0.')
    result = optimizers.optimize(JUMP, "shc", budget=20, seed=0, workers=1, env_kwargs={"n_steps": 60}, out=out,
                                 resume=True)
    assert json.loads((out / "best.json").read_text())["fitness"] == result.best_fitness


def test_workers_from_a_script_without_a_main_guard_are_refused_with_what_to_add(tmp_path):
    script = tmp_path / "search.py"
    script.write_text(f"from bsr_gym import optimizers\noptimizers.optimize('{JUMP}', 'shc', budget=4, workers=2, "
                      "env_kwargs={'n_steps': 50}, out='run')\n")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 1 and 'if __name__ == "__main__":' in out.stderr and "search.py:2" in out.stderr
    assert not (tmp_path / "run").exists()  # refused before the folder was made
    script.write_text(f"from bsr_gym import optimizers\nif __name__ == '__main__':\n    print(optimizers.optimize('{JUMP}', 'shc', "
                      "budget=4, workers=2, env_kwargs={'n_steps': 50}).best_fitness)\n")
    assert subprocess.run([sys.executable, str(script)], capture_output=True, timeout=120, cwd=tmp_path).returncode == 0



def test_a_per_step_agent_says_workers_do_not_apply_and_needs_no_main_guard(tmp_path):
    """An agent learns in its own process: --workers 2 is one line, not silently ignored; and a
    script without a main guard runs it, since no worker imports the script again."""
    twin = "BSR/MrJelloJumpControl-v0"
    one_line_error(bsr_gym("train", twin, "--optimizer", "ppo", "--steps", "670", "--workers", "2",
                           "--out", tmp_path / "run"), "workers and executors do not apply")
    assert not (tmp_path / "run").exists()
    script = tmp_path / "agent.py"
    script.write_text(f"from bsr_gym import optimizers\nprint(optimizers.optimize({twin!r}, 'ppo', steps=670, "
                      "n_steps=64, batch_size=32).best_fitness)\n")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]


def test_a_script_edited_while_it_runs_still_starts_its_next_search_on_workers(tmp_path):
    """A long script (stage after stage) whose file is edited during the run: the main-guard check
    reads the script as it was when it first checked, not the edited lines (it once refused the
    next stage's workers after 24 minutes of the first)."""
    script = tmp_path / "stages.py"
    script.write_text("import pathlib\nfrom bsr_gym.optimizers.evaluation import check_executor\n\n\n"
                      "def stage():\n    return check_executor(2, 'process')\n\n\n"
                      "if __name__ == '__main__':\n    stage()\n    path = pathlib.Path(__file__)\n"
                      "    path.write_text('\\n' * 40 + path.read_text())  # edited during the run\n"
                      "    print(stage())\n")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 0 and out.stdout.strip() == "2", out.stderr

def test_mr_jellos_camera_keeps_the_ground_in_view():
    """The camera follows him along the ground, not up: lifted, he is drawn higher in the frame."""
    import gymnasium as gym

    env = gym.make(JUMP, render_mode="rgb_array").unwrapped

    def top_row_of_him(lift: float) -> int:
        frame = env._frame(env.body.start + (0.0, 0.0, lift))
        red = (frame[:, :, 0] > 150) & (frame[:, :, 1] < 80)
        return int(np.flatnonzero(red.any(axis=1))[0])

    assert top_row_of_him(0.4) < top_row_of_him(0.0) - 20
    env.close()


def test_a_search_made_on_the_compiled_engine_replays_on_pybullet_as_make_run_confirms_it(tmp_path):
    out = tmp_path / "jump"
    trained = bsr_gym("train", JUMP, "--optimizer", "cmaes", "--budget", "40", "--env-kwarg", "backend=numba",
                      "--out", str(out), "--no-media")
    assert trained.returncode == 0, trained.stderr
    best = json.loads((out / "best.json").read_text())["fitness"]
    confirmed = bsr_gym("replay", str(out), "--env-kwarg", "backend=pybullet", "--no-video")
    assert confirmed.returncode == 0, confirmed.stderr
    assert f"(backend='pybullet'): fitness {best:.4f}" in confirmed.stdout
    one_line_error(bsr_gym("replay", str(out), "--env-kwarg", "wings=2", "--no-video"), "wings")
    one_line_error(bsr_gym("replay", "jello-jump", "--pretrained", "--env-kwarg", "backend=numba", "--no-video"),
                   "plays as it was recorded")
    # in a log (stderr not a terminal) progress is a line at a time, never the same update twice, timed from the start
    lines = [line for line in trained.stderr.splitlines() if "evals, best" in line]
    assert lines and lines[-1].startswith(f"{JUMP} cmaes: 40/40 evals, best {best:.4f}")
    assert len(lines) == len(set(lines)) and "\r" not in trained.stderr


@pytest.mark.parametrize("args, says", [
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    (["train", JUMP, "--workers", "x"], "--workers: invalid int value: 'x'"),
    (["train", JUMP, "--executor", "mpi"], "--executor: invalid choice: 'mpi'"),
    (["robustness", "bob-biped", "--set", "nope"], "--set: invalid choice: 'nope'"),
    (["replay"], "required: RUN_OR_VECTOR"),
    (["plot", "runs/a", "--frob"], "unrecognized arguments: --frob"),
    (["bench-opt", "--suite"], "--suite: expected one argument"),
])
def test_an_argument_the_parser_refuses_is_one_line_naming_it_and_the_help(args, says):
    """Every command's parser errors (unknown option, choice not offered, wrong type, missing value):
    one line on stderr, exit status 2, nothing run; the usage is one --help away."""
    result = bsr_gym(*args)
    one_line_error(result, says)
    assert "--help)" in result.stderr and not result.stdout


SCRIPTS = sorted(path for folder in ("benchmarks", "studies") for path in (ROOT / folder).glob("*.py" if folder == "benchmarks" else "*/*.py")
                 if "OneLineParser(" in path.read_text())


def test_every_script_with_options_parses_them_with_the_one_line_parser():
    """A script of benchmarks/ or studies/ that takes options builds its parser as bsr-gym does."""
    with_options = [path for folder in ("benchmarks", "studies") for path in (ROOT / folder).rglob("*.py")
                    if "add_argument(" in path.read_text()]
    assert len(SCRIPTS) >= 30 and set(with_options) == set(SCRIPTS), set(with_options) ^ set(SCRIPTS)


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda path: path.name)
def test_a_script_refuses_an_unknown_option_in_one_line(script):
    """(or the arguments it requires, where those are missing too: argparse says that first)"""
    result = cli_process.python(script, "--no-such-option")
    one_line_error(result, "error:")
    assert ("unrecognized arguments: --no-such-option" in result.stderr or "are required" in result.stderr) \
        and f"(see {script.name} --help)" in result.stderr, result.stderr
