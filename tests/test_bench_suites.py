"""bsr-bench: suite files checked field by field, curves and the report's numbers on hand-made
runs, a shipped reference cell rerun to its record, and a benchmark killed mid-run that ends with
the report of one left alone."""
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bsr_gym import cli
from bsr_gym.optimizers.run_folder import HISTORY_DTYPE, RunFolder
from bsr_gym.suites import Curve, Record, load_record, load_suite, references, shipped
from bsr_gym.suites.report import budgets, ecdf, leaderboard, normalized_scores, runtimes, write_report
from bsr_gym.suites.machine import environment_for, numerics, numpy_simd
from bsr_gym.suites.run import Cell, run_cell
from bsr_gym.suites.suite import parse_suite, tomllib

from . import cli_process

ROOT = Path(__file__).resolve().parents[1]
TINY = """format = "bsr-bench/v1"
name = "tiny"
version = 1
seeds = [0, 1]

[[tasks]]
name = "jump"
env = "BSR/MrJelloJump-v0"
env_kwargs = { backend = "numba", n_steps = 300 }
budget = 240
targets = [0.005, 0.01, 0.02]
"""
# slow enough to be killed inside a cell: 600 evaluations of 670 steps, a checkpoint every 100
KILLED = TINY.replace("budget = 240", "budget = 600").replace(", n_steps = 300", "")


def _history(best: list[float]) -> np.ndarray:
    rows = np.zeros(len(best), HISTORY_DTYPE)
    rows["best"] = best
    return rows


def test_a_curve_keeps_the_improvements_and_answers_budgets_and_targets():
    curve = Curve.of_history(_history([0.1, 0.1, 0.3, 0.3, 0.3, 0.7]))
    assert curve.points == ((1, 0.1), (3, 0.3), (6, 0.7)) and curve.spent == 6
    assert [curve.best_at(b) for b in (0, 1, 2, 5, 6, 99)] == [-math.inf, 0.1, 0.1, 0.3, 0.7, 0.7]
    assert [curve.runtime(t) for t in (0.05, 0.3, 0.5, 0.8)] == [1.0, 3.0, 6.0, math.inf]
    assert Curve.from_json(curve.as_json(), "here") == curve
    with pytest.raises(ValueError, match="must be finite and increase"):
        Curve.from_json({"evaluations": 3, "points": [[1, 0.5], [2, 0.4]]}, "here")


def _record(name: str, finals: dict[int, float], task: str = "jump") -> Record:
    return Record("tiny@1", name, {task: {seed: Curve(((1, value),), 240) for seed, value in finals.items()}}, {})


def test_a_curve_in_simulation_steps_counts_the_steps_used_when_the_best_improved():
    rows = _history([0.1, 0.1, 0.3, 0.3])
    rows["steps"] = [100, 250, 300, 520]  # used so far: the evaluations ended at different lengths
    curve = Curve.of_history(rows, "steps")
    assert curve.points == ((100, 0.1), (300, 0.3)) and curve.spent == 520 and curve.unit == "steps"
    assert curve.best_at(99) == -np.inf and curve.best_at(299) == 0.1 and curve.best_at(300) == 0.3
    assert curve.runtime(0.2) == 300 and curve.runtime(0.5) == np.inf
    assert Curve.from_json(curve.as_json(), "here") == curve and curve.as_json()["steps"] == 520
    with pytest.raises(ValueError, match="evaluations or steps"):
        Curve.from_json({"points": [], "evaluations": 3, "steps": 3}, "here")


STEPS = """format = "bsr-bench/v1"
name = "steps"
version = 1
seeds = [0]

[[tasks]]
name = "jump-mlp"
env = "BSR/MrJelloJumpPolicy-v0"
env_kwargs = { policy = "mlp", twin_kwargs = { backend = "numba" } }
agent_env = "BSR/MrJelloJumpControl-v0"
agent_env_kwargs = { backend = "numba" }
steps = 2010
targets = [0.001, 0.01]
"""


def test_a_task_in_simulation_steps_searches_the_policy_env_and_an_agent_learns_on_the_twin(tmp_path):
    """The RL-against-evolution protocol: the same steps for a search of the policy's weights and an
    SB3 agent acting per step on the twin, each curve in steps, each run where its family runs."""
    pytest.importorskip("stable_baselines3")
    task = parse_suite(tomllib.loads(STEPS)).tasks[0]
    assert task.unit == "steps" and task.budget_keywords() == {"steps": 2010}
    for optimizer, env, hp in (("random", "BSR/MrJelloJumpPolicy-v0", ()),
                               ("ppo", "BSR/MrJelloJumpControl-v0", (("batch_size", 32), ("n_steps", 64)))):
        cell = Cell(task, optimizer, 0, hp)
        curve = run_cell(cell, tmp_path)
        run = RunFolder(cell.folder(tmp_path))
        history = run.history()
        assert json.loads((run.path / "config.json").read_text())["env_id"] == env, optimizer
        assert curve.unit == "steps" and curve.spent == history["steps"][-1] >= 2010, optimizer
        improved = np.flatnonzero(np.diff(np.concatenate([[-np.inf], history["best"]])) > 0)
        assert curve.points == tuple(zip(history["steps"][improved].tolist(), history["best"][improved].tolist()))


def test_the_normalized_score_is_0_for_random_search_and_1_for_the_best_reference():
    suite = parse_suite(tomllib.loads(TINY))
    refs = {"random": _record("random", {0: 0.0, 1: 0.1, 2: 0.5}), "cmaes": _record("cmaes", {0: 0.9, 1: 1.1})}
    mine = {"mine": _record("mine", {0: 0.4, 1: 0.8})}  # median 0.6, random's median 0.1 (its mean 0.2), the best's 1.0
    scores = normalized_scores(suite, {**refs, **mine}, refs)
    assert scores["random"]["jump"] == 0.0 and scores["cmaes"]["jump"] == 1.0
    assert scores["mine"]["jump"] == pytest.approx(0.5 / 0.9)
    board = leaderboard(suite, {**refs, **mine}, refs)
    assert [row["optimizer"] for row in board] == ["cmaes", "mine", "random"] and board[0]["rank"] == 1
    assert math.isnan(normalized_scores(suite, mine, {"cmaes": refs["cmaes"]})["mine"]["jump"])  # no random search: no zero


def test_runtimes_and_their_ecdf_count_every_task_seed_and_target():
    suite = parse_suite(tomllib.loads(TINY))  # targets 0.005, 0.01, 0.02; budget 240
    record = Record("tiny@1", "x", {"jump": {0: Curve(((24, 0.006), (120, 0.015)), 240), 1: Curve(((240, 0.03),), 240)}}, {})
    values = runtimes(suite, record)
    assert values.tolist() == [0.1, 0.5, math.inf, 1.0, 1.0, 1.0]
    assert ecdf(values, np.array([0.05, 0.1, 0.5, 1.0])).tolist() == [0.0, 1 / 6, 2 / 6, 5 / 6]
    assert budgets(240) == [15, 30, 60, 120, 240] and budgets(3) == [1, 3]


@pytest.mark.parametrize("change, says", [
    (lambda s: s.replace('format = "bsr-bench/v1"', 'format = "bsr-bench/v9"'), "format must be 'bsr-bench/v1'"),
    (lambda s: s.replace("budget = 240\n", ""), "tasks\\[0\\] \\(jump\\): a task has one budget: budget .* or steps"),
    (lambda s: s.replace("budget = 240", "budget = 240\nsteps = 2000"), "a task has one budget"),
    (lambda s: s.replace("budget = 240", "steps = 0"), "steps must be at least 1 simulation step, got 0"),
    (lambda s: s.replace("budget = 240", 'budget = 240\nagent_env = "BSR/RexWalk-v0"'), "agent_env must be a per-step twin"),
    (lambda s: s.replace("budget = 240", 'budget = 240\nagent_env_kwargs = { backend = "numba" }'),
     "agent_env_kwargs without agent_env"),
    (lambda s: s.replace("budget = 240", 'budget = 240\nagent_env = "BSR/MrJelloJumpControl-v0"\n'
                         'agent_env_kwargs = { frame_skip = 0 }'), "BSR/MrJelloJumpControl-v0 cannot be made with agent_env_kwargs"),
    (lambda s: s.replace("budget = 240", "budget = 0"), "budget must be at least 1 evaluation, got 0"),
    (lambda s: s.replace("BSR/MrJelloJump-v0", "BSR/Nope-v0"), "unknown env 'BSR/Nope-v0'"),
    (lambda s: s.replace("n_steps = 300", "n_stepz = 300"), "cannot be made with .*unknown mass-spring parameters \\['n_stepz'\\]"),
    (lambda s: s.replace("BSR/MrJelloJump-v0", "BSR/RexWalk-v0"), "BSR/RexWalk-v0 cannot be made with .*'numba'"),  # a lattice's engine
    (lambda s: s.replace("targets = [0.005, 0.01, 0.02]", "targets = [0.01, 0.005]"), "targets must be .* increasing"),
    (lambda s: s.replace("seeds = [0, 1]", "seeds = [1, 1]"), "seeds must be a non-empty list of distinct"),
    (lambda s: s.replace('name = "jump"', 'name = "jump"\nbudgte = 3'), "unknown field 'budgte'"),
    (lambda s: s + "[[[", "not a TOML suite file"),
    (lambda s: s.replace("budget = 240", 'budget = 240\nheld_out = "flat"'), "held_out scores a figure with feet .* is a lattice"),
    (lambda s: s.replace("BSR/MrJelloJump-v0", "BSR/RexWalk-v0").replace('backend = "numba", n_steps = 300', 'n_steps = 30')
     .replace("budget = 240", 'budget = 240\nheld_out = "icy"'), "held_out must be one of flat, bumpy"),
])
def test_a_bad_suite_file_is_one_error_naming_the_field_and_exit_2_on_the_command_line(tmp_path, capsys, change, says):
    path = tmp_path / "suite.toml"
    path.write_text(change(TINY))
    with pytest.raises(ValueError, match=says):
        load_suite(path)
    assert cli.main(["bench-opt", "--suite", str(path), "--optimizer", "random", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # refused before anything is written


def test_bad_arguments_are_one_line_and_exit_2_and_nothing_of_the_users_is_touched(tmp_path, capsys):
    suite = tmp_path / "tiny.toml"
    suite.write_text(TINY)
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "notes.txt").write_text("mine")
    (tmp_path / "file").write_text("x")
    other = tmp_path / "other"
    other.mkdir()
    (other / "bench.json").write_text('{"format": "bsr-bench/v1", "suite": "quick@1"}')
    for args, says in ((["--suite", "nope"], "no suite 'nope'"), (["--optimizer", "nope"], "unknown optimizer 'nope'"),
                       (["--out", str(tmp_path / "file")], "is a file"), (["--out", str(theirs)], "other files in it"),
                       (["--out", str(other)], "holds a benchmark of suite 'quick@1'"), (["--workers", "0"], "at least 1"),
                       (["--against", "nope"], "no reference 'nope'"), (["--hp", "cmaes:sigma0=0.1"], "OPTIMIZER one of random")):
        argv = {"--suite": str(suite), "--optimizer": "random", "--out": str(tmp_path / "new"), **dict(zip(args[::2], args[1::2]))}
        assert cli.main(["bench-opt", *[x for kv in argv.items() for x in kv]]) == 2, args
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and says in err, (args, err)
    assert (theirs / "notes.txt").read_text() == "mine" and sorted(p.name for p in theirs.iterdir()) == ["notes.txt"]


BUILT_IN = {"random", "shc", "sa", "sphc", "sphc-random", "cmaes", "ppo", "sac", "td3"}


def test_the_shipped_suites_are_quick_standard_and_the_rl_study():
    assert set(shipped()) == {"quick", "standard", "rl-vs-evolution"}


@pytest.mark.parametrize("name", ["quick", "standard"])
def test_a_shipped_suite_s_references_cover_every_cell_of_every_built_in_optimizer(name):
    suite = load_suite(name)
    refs = references(suite.label)
    assert set(refs) == BUILT_IN
    for optimizer, record in refs.items():
        assert record.suite == suite.label and set(record.curves) == {t.name for t in suite.tasks}, optimizer
        for task in suite.tasks:
            curves = record.curves[task.name]
            assert set(curves) == set(suite.seeds), (optimizer, task.name)
            assert all(c.spent == task.budget for c in curves.values()), (optimizer, task.name)
            assert all((c.held_out is None) == (task.held_out is None) for c in curves.values()), (optimizer, task.name)
        assert record.made["machine"] and record.made["numpy_simd"] and record.made["blas"], optimizer
        assert f"bsr-gym bench-opt --suite {name}" in record.made["command"], optimizer


RERUN = """import json, sys
from pathlib import Path
from bsr_gym.suites import load_suite
from bsr_gym.suites.machine import numerics
from bsr_gym.suites.run import Cell, run_cell
suite, task, optimizer, seed, out = sys.argv[1:]
curve = run_cell(Cell(load_suite(suite).task(task), optimizer, int(seed)), Path(out))
print(json.dumps({"curve": curve.as_json(), "numerics": numerics()}))
"""


def _in_a_new_process(code: str, *args: str, environment: dict[str, str]) -> dict:
    said = subprocess.run([sys.executable, "-c", code, *args], env={**os.environ, **environment}, capture_output=True,
                          text=True, check=True)
    return json.loads(said.stdout.splitlines()[-1])


@pytest.mark.parametrize("suite, task, optimizer", [("quick", "jello-jump", "random"), ("quick", "jello-jump", "cmaes"),
                                                    ("standard", "worm-crawl", "cmaes")])
def test_a_shipped_reference_cell_reruns_to_its_record(tmp_path, suite, task, optimizer):
    """Bit for bit, in a new process that computes as the record's machine did: numpy's SIMD level
    and OpenBLAS's kernels (CMA-ES's curve moves in the last bits with either: bsr_gym.suites.machine)."""
    loaded = load_suite(suite)
    record, seed = references(loaded.label)[optimizer], loaded.seeds[1]
    there = _in_a_new_process(RERUN, suite, task, optimizer, str(seed), str(tmp_path),
                              environment=environment_for(record.made))
    made = {key: record.made[key] for key in there["numerics"]}
    if there["numerics"] != made:
        pytest.skip(f"this CPU cannot compute as the record's machine did ({there['numerics']}, not {made})")
    assert Curve.from_json(there["curve"], "the rerun") == record.curves[task][seed]


def test_a_new_process_given_a_record_s_environment_computes_as_its_machine():
    code = "import json; from bsr_gym.suites.machine import numerics; print(json.dumps(numerics()))"
    assert _in_a_new_process(code, environment=environment_for(numerics())) == numerics()
    if numpy_simd() not in ("X86_V3", "X86_V4"):
        pytest.skip(f"numpy here is {numpy_simd()}: it cannot compute as an AVX2 machine with Haswell's kernels")
    avx2 = {"numpy_simd": "X86_V3", "blas": "Haswell"}
    assert _in_a_new_process(code, environment=environment_for(avx2)) == avx2


def test_a_record_file_runs_nothing_and_a_broken_one_is_one_error(tmp_path):
    path = tmp_path / "r.json"
    path.write_text('{"format": "bsr-bench-record/v1", "suite": "tiny@1", "optimizer": "x", "curves": {"jump": {"0": [1]}}}')
    with pytest.raises(ValueError, match="a curve is"):
        load_record(path)
    path.write_bytes(b"\x80\x04K\x01.")  # a pickle is not read as one
    with pytest.raises(ValueError, match="not a readable bsr-bench record"):
        load_record(path)


def _bench(tmp_path: Path, out: Path) -> cli_process.Started:
    """bsr-gym bench-opt on the tiny suite: the docs' plug-in (advertised as an installed package) and random search."""
    dist = tmp_path / "bsr_plugin_example-0.1.0.dist-info"
    if not dist.exists():
        dist.mkdir()
        (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: bsr-plugin-example\nVersion: 0.1.0\n")
        (dist / "entry_points.txt").write_text("[bsr_gym.optimizers]\none-plus-one = bsr_plugin_example:OnePlusOne\n")
        (tmp_path / "tiny.toml").write_text(KILLED)
    theirs = os.pathsep.join(filter(None, [str(tmp_path), str(ROOT / "examples" / "plugin_optimizer"),
                                           os.environ.get("PYTHONPATH")]))
    return cli_process.start("bench-opt", "--suite", tmp_path / "tiny.toml", "--optimizer", "one-plus-one", "random",
                             "--workers", "2", "--out", out, "--quiet", env={**os.environ, "PYTHONPATH": theirs},
                             new_session=True)


@pytest.mark.long
def test_a_benchmark_killed_mid_run_and_rerun_ends_with_the_report_of_one_left_alone(tmp_path):
    whole = _bench(tmp_path, tmp_path / "whole")
    stdout, stderr = whole.communicate(timeout=300)
    assert whole.returncode == 0, stderr
    assert "| `one-plus-one` (run here) |" in stdout and "| `random` (run here) |" in stdout
    killed = _bench(tmp_path, tmp_path / "killed")
    runs, deadline = tmp_path / "killed" / "runs", time.time() + 120
    while killed.poll() is None and time.time() < deadline:  # until some cell has checkpointed and some has not ended
        checkpoints = list(runs.glob("*/*/*/checkpoint.npz")) if runs.is_dir() else []
        if any(not RunFolder(c.parent).finished for c in checkpoints):  # its status says so at every checkpoint
            break
        time.sleep(0.01)
    os.killpg(killed.pid, signal.SIGKILL)  # the driver and its workers, at once
    killed.communicate()
    assert not (tmp_path / "killed" / "report").exists(), "the run ended before it could be killed"
    rerun = _bench(tmp_path, tmp_path / "killed")
    stdout, stderr = rerun.communicate(timeout=300)
    assert rerun.returncode == 0, stderr
    for name in ("report.md", "leaderboard.csv", "leaderboard.md", "fixed_budget.csv", "ecdf.png", "curves.png"):
        assert (tmp_path / "killed" / "report" / name).read_bytes() == (tmp_path / "whole" / "report" / name).read_bytes(), name
    cells = sorted((tmp_path / "killed" / "runs").glob("*/*/*/*"))
    written = {path: path.stat().st_mtime_ns for path in cells if path.name != "lock"}
    again = _bench(tmp_path, tmp_path / "killed")  # finished: every cell is read, none run again
    again.communicate(timeout=300)
    assert again.returncode == 0
    assert {path: path.stat().st_mtime_ns for path in written} == written
    for history in (tmp_path / "killed" / "runs").glob("*/*/*/history.csv"):
        assert len(history.read_text().splitlines()) == 1 + 600, history


def test_the_report_is_recomputed_from_records_alone_to_the_same_bytes(tmp_path):
    quick = load_suite("quick")
    refs = references(quick.label)
    for folder in ("a", "b"):
        write_report(quick, refs, refs, [], tmp_path / folder)
    for name in ("report.md", "leaderboard.csv", "leaderboard.md", "fixed_budget.csv", "ecdf.png", "curves.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    board = (tmp_path / "a" / "leaderboard.csv").read_text().splitlines()
    assert board[0] == "rank,optimizer,score,targets_reached,tasks" and len(board) == 1 + len(refs)


@pytest.mark.parametrize("name", ["quick", "standard"])
def test_the_docs_leaderboard_is_the_one_the_shipped_references_give(name):
    from bsr_gym.suites.report import held_out, held_out_table, leaderboard_table

    suite = load_suite(name)
    refs = references(suite.label)
    table = "\n".join(leaderboard_table(leaderboard(suite, refs, refs)))
    heading = f"## The built-in optimizers on `{name}`"
    docs = (ROOT / "docs" / "benchmark.md").read_text()
    assert heading in docs
    section = docs.split(heading, 1)[1].split("\n## ", 1)[0]
    assert table in section, table
    held = held_out(suite, refs)
    assert bool(held) == any(task.held_out for task in suite.tasks)
    assert "\n".join(held_out_table(held)) in section or not held, held


def test_a_held_out_task_plays_each_runs_best_on_the_held_out_set_once(tmp_path):
    """The cell's best controller on the 24 held-out pushes and starts, measured as the robustness
    command measures it, kept in held_out.json, read back (not played again) and reported."""
    from bsr_gym.robustness import robustness_report
    from bsr_gym.suites.report import held_out

    text = (TINY.replace("BSR/MrJelloJump-v0", "BSR/RexWalk-v0").replace('backend = "numba", n_steps = 300', 'backend = "mujoco"')
            .replace("budget = 240", 'budget = 3\nheld_out = "flat"'))
    suite = parse_suite(tomllib.loads(text))
    cell = Cell(suite.tasks[0], "random", 0)
    curve = run_cell(cell, tmp_path)
    best = RunFolder(cell.folder(tmp_path)).best()
    report = robustness_report("BSR/RexWalk-v0", np.asarray(best["x"]), {"backend": "mujoco"}, "flat", footfalls=False)
    assert curve.held_out == (report.survival_rate, float(np.mean([r.fitness for r in report.results])))
    saved = cell.folder(tmp_path) / "held_out.json"
    written = saved.stat().st_mtime_ns
    assert run_cell(cell, tmp_path) == curve and saved.stat().st_mtime_ns == written  # read, not played again
    record = Record(suite.label, "random", {"jump": {0: curve}}, {})
    assert Curve.from_json(curve.as_json(), "here") == curve
    rows = held_out(suite, {"random": record})
    assert rows == [{"task": "jump", "optimizer": "random", "set": "flat", "survived": curve.held_out[0],
                     "fitness": curve.held_out[1], "seeds": 1}]
    write_report(suite, {"random": record}, {"random": record}, ["random"], tmp_path / "report", plots=False)
    assert "## Held out" in (tmp_path / "report" / "report.md").read_text() and (tmp_path / "report" / "held_out.csv").is_file()
