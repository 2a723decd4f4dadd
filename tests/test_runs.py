"""Workers, Ray, dying workers, run folders that survive kill -9, and the bsr-gym command."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from bsr_gym import optimizers
from bsr_gym.optimizers.evaluation import ProcessEvaluator, SerialEvaluator
from bsr_gym.sources import controller_source

from .conftest import evaluate_killing_a_worker

JUMP = "BSR/MrJelloJump-v0"
CHEAP = {"n_steps": 120}


@pytest.mark.xdist_group("ray")  # local Ray clusters one at a time, with tests/test_cluster.py's
def test_same_result_for_one_two_workers_and_ray():
    ray = pytest.importorskip("ray")
    kwargs = dict(budget=24, seed=5, env_kwargs=CHEAP, batch_size=6, initial=12, population=4)
    one = optimizers.optimize(JUMP, "sphc", workers=1, **kwargs)
    two = optimizers.optimize(JUMP, "sphc", workers=2, **kwargs)
    try:
        on_ray = optimizers.optimize(JUMP, "sphc", workers=2, executor="ray", **kwargs)  # starts a local Ray
    finally:
        ray.shutdown()
    for other in (two, on_ray):
        np.testing.assert_array_equal(other.history["fitness"], one.history["fitness"])
        np.testing.assert_array_equal(other.best_x, one.best_x)


def test_a_worker_killed_mid_evaluation_is_replaced_and_its_evaluation_rerun():
    batch = np.random.default_rng(0).uniform(-1, 1, (12, 250))
    expected = SerialEvaluator(JUMP)(batch)[0]
    evaluator = ProcessEvaluator(JUMP, 2)
    try:
        fitness, victim = evaluate_killing_a_worker(evaluator, batch, 0.1)  # 0.2 s of work: the kill lands mid-batch
        assert fitness == expected
        assert evaluator.retried >= 1
        assert victim not in evaluator.pids()
    finally:
        evaluator.close()


def _train_command(out, budget=160, extra=(), every=20, optimizer="sa"):
    return [sys.executable, "-m", "bsr_gym.cli", "train", JUMP, "--optimizer", optimizer, "--budget", str(budget),
            "--seed", "3", "--workers", "1", "--out", str(out), "--checkpoint-every", str(every), "--quiet",
            "--no-media", "--env-kwarg", "n_steps=120", *extra]


@pytest.mark.parametrize("optimizer", ["sa", "ppo"])  # a pickled search; an SB3 agent, resumed by replay
def test_resume_after_kill_9_ends_like_the_uninterrupted_run(tmp_path, optimizer):
    reference = optimizers.optimize(JUMP, optimizer, budget=160, seed=3, workers=1, env_kwargs=CHEAP)
    out = tmp_path / "run"
    process = subprocess.Popen(_train_command(out, every=50, optimizer=optimizer), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:  # past a checkpoint, with rows evaluated after it: those must not count twice
        status, history = out / "status.json", out / "history.csv"
        if status.exists() and (done := json.loads(status.read_text())["done"]) >= 50 \
                and len(history.read_text().splitlines()) - 1 >= done + 5:
            break
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.wait()
    status = json.loads((out / "status.json").read_text())
    assert not status["finished"], "the run finished before it could be killed; make it longer"
    checkpointed = optimizers.RunFolder(out).checkpoint()["done"]
    before = optimizers.RunFolder(out).history()
    assert len(before) > checkpointed  # rows after the checkpoint were written: the resume must drop them
    subprocess.run([sys.executable, "-m", "bsr_gym.cli", "train", "--resume", "--out", str(out), "--quiet",
                    "--no-media", "--workers", "1"], check=True, capture_output=True)
    history = optimizers.RunFolder(out).history()
    np.testing.assert_array_equal(history["fitness"], reference.history["fitness"])
    np.testing.assert_array_equal(history["index"], np.arange(160))
    best = optimizers.RunFolder(out).best()
    assert best["fitness"] == reference.best_fitness and best["x"] == reference.best_x.tolist()
    assert json.loads((out / "status.json").read_text())["finished"]


@pytest.mark.parametrize("agent", ["ppo", "sac", "td3"])
def test_an_sb3_agent_on_the_one_step_env_resumes_by_replay_bit_for_bit(tmp_path, agent):
    """SB3's learner is a live thread and does not pickle: a resume makes the agent anew and tells it
    the run's recorded fitness again, without simulating, which brings it to where the run was."""
    reference = optimizers.optimize(JUMP, agent, budget=120, seed=4, workers=1, env_kwargs=CHEAP)
    out = tmp_path / "run"
    optimizers.optimize(JUMP, agent, budget=120, seed=4, workers=1, env_kwargs=CHEAP, out=out, checkpoint_every=60,
                        callback=lambda opt, h: len(h) < 90)  # stops past the checkpoint, like a kill
    state = optimizers.RunFolder(out).checkpoint()
    assert state["done"] == 60 and state["optimizer"] is None  # the checkpoint holds only the history
    before = optimizers.load_history(out)[:60]
    resumed = optimizers.optimize(JUMP, agent, budget=120, seed=4, workers=2, env_kwargs=CHEAP, out=out, resume=True)
    np.testing.assert_array_equal(resumed.history["fitness"], reference.history["fitness"])
    np.testing.assert_array_equal(resumed.best_x, reference.best_x)
    np.testing.assert_array_equal(resumed.history[:60], before)  # not evaluated again: their times are the first run's


def test_a_replay_that_asks_for_other_controllers_is_refused_and_frees_the_folder(tmp_path):
    out = tmp_path / "run"
    optimizers.optimize(JUMP, "ppo", budget=60, seed=4, workers=1, env_kwargs=CHEAP, out=out, checkpoint_every=30,
                        callback=lambda opt, h: len(h) < 40)
    folder = optimizers.RunFolder(out)
    state = folder.checkpoint()
    state["asked"] = "0" * 64  # as if the run had asked for other controllers than a replay does
    folder.write_checkpoint(state)
    for _ in range(2):  # the second try gets the same answer, not "in use"
        with pytest.raises(ValueError, match="asked for other controllers than the run did"):
            optimizers.optimize(JUMP, "ppo", budget=60, seed=4, workers=1, env_kwargs=CHEAP, out=out, resume=True)


def test_cmaes_resumes_bit_for_bit(tmp_path):
    reference = optimizers.optimize(JUMP, "cmaes", budget=60, seed=1, workers=1, env_kwargs=CHEAP)
    out = tmp_path / "run"
    optimizers.optimize(JUMP, "cmaes", budget=60, seed=1, workers=1, env_kwargs=CHEAP, out=out,
                        checkpoint_every=20, callback=lambda opt, h: len(h) < 40)  # stops early, like a kill
    resumed = optimizers.optimize(JUMP, "cmaes", budget=60, seed=1, workers=1, env_kwargs=CHEAP, out=out, resume=True)
    np.testing.assert_array_equal(resumed.history["fitness"], reference.history["fitness"])


def test_a_run_from_before_the_steps_column_resumes(tmp_path):
    """Checkpoints and history files written before ``steps`` was recorded still resume."""
    reference = optimizers.optimize(JUMP, "shc", budget=30, seed=2, workers=1, env_kwargs=CHEAP)
    out = tmp_path / "run"
    optimizers.optimize(JUMP, "shc", budget=30, seed=2, workers=1, env_kwargs=CHEAP, out=out,
                        checkpoint_every=10, callback=lambda opt, h: len(h) < 20)
    state = optimizers.RunFolder(out).checkpoint()
    del state["cpu"]
    fields = ["index", "fitness", "best", "elapsed"]
    state["history"] = state["history"][fields].astype(np.dtype([(f, state["history"].dtype[f]) for f in fields]))
    optimizers.RunFolder(out).write_checkpoint({k: v for k, v in state.items() if k != "format"})  # as it was then
    lines = (out / "history.csv").read_text().splitlines()
    (out / "history.csv").write_text("".join(",".join(line.split(",")[:4]) + "\n" for line in lines))
    old = optimizers.load_history(out)
    assert old["steps"][0] == -1 and np.isnan(old["cpu"]).all()  # the old file reads, steps and cpu unknown
    resumed = optimizers.optimize(JUMP, "shc", budget=30, seed=2, workers=1, env_kwargs=CHEAP, out=out, resume=True)
    np.testing.assert_array_equal(resumed.history["fitness"], reference.history["fitness"])
    assert np.isnan(resumed.history["cpu"]).all()  # unknown before the resume, so unknown after it


def test_a_history_from_before_the_cpu_column_reads_with_cpu_unknown(tmp_path):
    out = tmp_path / "run"
    optimizers.optimize(JUMP, "random", budget=6, seed=0, workers=1, env_kwargs=CHEAP, out=out)
    new = optimizers.load_history(out)
    lines = (out / "history.csv").read_text().splitlines()
    assert lines[0] == "index,fitness,best,elapsed,steps,cpu"
    (out / "history.csv").write_text("".join(",".join(line.split(",")[:5]) + "\n" for line in lines))
    old = optimizers.load_history(out)
    np.testing.assert_array_equal(old["steps"], new["steps"])
    assert np.isnan(old["cpu"]).all() and (new["cpu"] > 0).all()


def test_broken_and_foreign_folders_get_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="not a bsr-gym run folder"):
        optimizers.optimize(JUMP, "random", budget=2, workers=1, out=tmp_path, resume=True)
    (tmp_path / "config.json").write_text('{"format": "something-else"}')
    with pytest.raises(ValueError, match="not a bsr-gym run configuration"):
        optimizers.RunFolder(tmp_path).config
    run = tmp_path / "run"
    optimizers.optimize(JUMP, "random", budget=4, workers=1, env_kwargs=CHEAP, out=run, checkpoint_every=2)
    (run / "checkpoint.npz").write_bytes(b"PK\x03\x04garbage")
    with pytest.raises(ValueError, match="not a readable bsr-gym checkpoint"):
        optimizers.optimize(JUMP, "random", budget=4, workers=1, env_kwargs=CHEAP, out=run, resume=True)
    with pytest.raises(ValueError, match="started with different seed"):
        optimizers.optimize(JUMP, "random", budget=4, seed=9, workers=1, env_kwargs=CHEAP, out=run, resume=True)
    with pytest.raises(ValueError, match="already holds a run"):
        optimizers.optimize(JUMP, "random", budget=4, workers=1, env_kwargs=CHEAP, out=run)


def _cli(*args, check=True):
    return subprocess.run([sys.executable, "-m", "bsr_gym.cli", *args], capture_output=True, text=True, check=check)


def test_cli_unknown_names_list_the_valid_ones_and_exit_2():
    for args, valid in ((["train", "BSR/Nope-v0"], "BSR/RexWalk-v0"), (["train", JUMP, "--optimizer", "nope"], "cmaes"),
                        (["replay", "x", "--env", "nope"], "BSR/MrJelloJump-v0"), (["frobnicate"], "train")):
        out = _cli(*args, check=False)
        assert out.returncode == 2 and valid in out.stderr, (args, out.stderr)


def test_cli_list_train_replay_plot_compose(tmp_path):
    listing = _cli("list").stdout
    assert "BSR/RexWalk-v0" in listing and "time=87" in listing and "time=250" in listing
    walk, turn = tmp_path / "walk", tmp_path / "turn"
    _cli("train", "BSR/RexWalk-v0", "--optimizer", "random", "--budget", "4", "--workers", "1", "--out", str(walk),
         "--quiet", "--env-kwarg", "n_steps=100")
    assert {"config.json", "history.csv", "best.json", "learning_curve.png", "best.gif"} <= {p.name for p in walk.iterdir()}
    _cli("train", "BSR/RexTurn-v0", "--optimizer", "random", "--budget", "2", "--workers", "1", "--out", str(turn),
         "--quiet", "--no-media")
    video = tmp_path / "walk.mp4"
    _cli("replay", str(walk), "--out", str(video))
    assert video.stat().st_size > 1000
    _cli("plot", str(walk), str(turn), "--out", str(tmp_path / "plots"))
    assert (tmp_path / "plots" / "best_so_far.png").is_file()
    composed = _cli("compose", str(walk), str(turn), "--out", str(tmp_path / "both.gif")).stdout
    assert "BSR/RexTurn-v0" in composed and (tmp_path / "both.gif").is_file()
    assert "--gui needs a display" in _cli("replay", str(walk), "--gui", check=False).stderr or os.environ.get("DISPLAY")


def test_cli_warm_start_from_a_shipped_controller(tmp_path):
    from bsr_gym import pretrained

    jump = pretrained.load("jello-jump")
    _cli("train", JUMP, "--optimizer", "shc", "--x0", "jello-jump", "--budget", "2", "--workers", "1",
         "--out", str(tmp_path / "warm"), "--quiet", "--no-media")
    first = optimizers.load_history(tmp_path / "warm")["fitness"][0]
    assert jump.matches(first)  # its first evaluation is x0
    assert json.loads((tmp_path / "warm" / "best.json").read_text())["fitness"] >= first
    for source, says in (("rex-walk", "was found on BSR/RexWalk-v0, not"), ("nope", "neither a shipped controller"),
                         ("bob-biped-time", "was found on BSR/BobBiped-v0, not")):
        out = _cli("train", JUMP, "--x0", source, "--budget", "2", check=False)
        assert out.returncode == 2 and says in out.stderr, (source, out.stderr)
    out = _cli("train", "BSR/BobBiped-v0", "--x0", "bob-biped-time", "--budget", "2", check=False)
    assert out.returncode == 2 and "found with controller='time'; this run has controller='sensor'" in out.stderr, out.stderr


def _rl_study(part: str = ""):
    """examples/rl_study.py (or its ``_methods`` or ``_report`` part) as a module: scripts of the
    repository, not of the package, which import each other as a script run from examples/ does."""
    import importlib

    examples = str(Path(__file__).parents[1] / "examples")
    if examples not in sys.path:
        sys.path.insert(0, examples)
    return importlib.import_module(f"rl_study{part}")


def test_a_study_run_leaves_a_record_that_is_its_curve_and_marks_it_done(tmp_path):
    """examples/rl_study.py: the record of a finished run draws the run's best-so-far curve exactly
    (only the rows where it changes are kept), and a run whose record exists is not run again."""
    study = _rl_study()
    out, records = tmp_path / "runs", tmp_path / "records"
    job = (JUMP, "BSR cmaes", 0, 6000, str(out), str(records))
    record = Path(study.run(job))
    assert record == study.record_of(records, JUMP, "BSR cmaes", 0, 6000) and record.is_file()
    full = optimizers.load_history(study.folder_of(out, JUMP, "BSR cmaes", 0))
    kept = _rl_study("_report").history_of(json.loads(record.read_text()))
    assert len(kept) < len(full)
    x = np.linspace(1, full["steps"][-1], 500)

    def best_so_far(h):  # at any step count, as the plots read it
        return np.r_[np.nan, h["best"]][np.searchsorted(h["steps"], x, side="right")]

    np.testing.assert_array_equal(best_so_far(kept), best_so_far(full))
    assert json.loads(record.read_text())["replayable"] == full["best"][-1]
    numerics = json.loads(record.read_text())["numerics"]  # what its floats depended on: kernels, CPU
    assert numerics["cpu"] and numerics["blas"] and all(name.startswith("openblas") for name in numerics["blas"])
    env_id, x, env_kwargs = controller_source(str(record), None)  # its best controller, played again
    env = gym.make(env_id, **env_kwargs)
    env.reset(seed=0)
    assert env.step(x)[1] == full["best"][-1]
    stamp = record.stat().st_mtime_ns
    study.run(job)  # done: neither rerun nor rewritten
    assert record.stat().st_mtime_ns == stamp
    assert not list(records.rglob("*.part"))


def test_a_study_run_whose_record_fails_says_so_at_once_and_is_recorded_at_the_next_start(tmp_path, capsys,
                                                                                        monkeypatch):
    """A finished run whose record cannot be written (an import failing in the record's
    code, as one did) is reported in its own line when it happens, not when the pool reaches it, and is not
    run again: the next start records its finished folder."""
    study = _rl_study()
    out, records = tmp_path / "runs", tmp_path / "records"
    job = (JUMP, "BSR shc", 0, 3000, str(out), str(records))

    def broken(folder, where):
        raise ImportError("cannot import name 'policy_return'")

    with monkeypatch.context() as patch:
        patch.setattr(study, "replayable", broken)
        assert study.run(job) == str(study.folder_of(out, JUMP, "BSR shc", 0))
    said = capsys.readouterr().out
    assert "BSR shc seed 0: best" in said and "BSR shc seed 0: FAILED after" in said and "policy_return" in said
    folder = study.folder_of(out, JUMP, "BSR shc", 0)
    assert optimizers.RunFolder(folder).finished and not list(records.rglob("*.json"))
    history = (folder / "history.csv").read_bytes()
    record = Path(study.run(job))
    assert record.is_file() and (folder / "history.csv").read_bytes() == history  # recorded, not run again
    assert json.loads(record.read_text())["replayable"] == optimizers.load_history(folder)["best"][-1]


def test_closing_the_workers_stops_them_at_once_even_mid_batch():
    """A Ctrl-C lands mid-batch; the driver then closes the evaluator, which must not wait for the
    workers' running evaluations (waiting on an interrupted pool can hang for good)."""
    from bsr_gym.optimizers.evaluation import _run_in_worker

    evaluator = ProcessEvaluator(JUMP, 2)
    batch = np.random.default_rng(0).uniform(-1, 1, (600, 250))  # tens of seconds of work per worker
    evaluator(batch[:2])  # the workers are up
    pids = evaluator.pids()
    busy = [evaluator.pool.submit(_run_in_worker, share, None) for share in np.array_split(batch, 2)]
    time.sleep(0.5)
    assert not any(future.done() for future in busy)
    start = time.perf_counter()
    evaluator.close()
    assert time.perf_counter() - start < 10
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_the_study_report_names_the_winner_of_each_comparison_and_the_leader_at_each_budget():
    """examples/rl_study.py's verdict reads only records: the 2 x 2 cells by mean replayable fitness,
    and the best-so-far leader at each budget (which changes when a slow starter overtakes)."""
    report = _rl_study("_report")

    def record(replayable, steps, best):
        return {"replayable": replayable, "history": {"index": list(range(len(steps))), "best": best,
                                                      "elapsed": steps, "steps": steps, "cpu": steps}}

    done = {"BSR cmaes": [record(2.0, [1_000, 600_000], [0.1, 2.0])] * 3,  # late but far
            "mlp ppo": [record(-1.0, [1_000, 150_000], [0.5, 0.9])] * 3,  # early, and its final policy keeps little
            "linear cmaes": [record(0.5, [1_000], [0.5]), record(0.7, [1_000], [0.7])]}
    lines = "\n".join(report.verdict(done, 2_000_000, 3))
    # a method with no record yet (SAC not run, say) leaves the verdict provisional too
    assert ("Provisional: fewer than 3 seeds recorded for BSR sphc (0), BSR shc (0), BSR sa (0), BSR ppo (0), "
            "linear cmaes (2), mlp cmaes (0), mlp sac (0).") in lines
    assert "Provisional" not in "\n".join(report.verdict(done, 2_000_000, 3, methods=("BSR cmaes", "mlp ppo")))
    assert "Winner: **BSR cmaes** 2.000 against linear cmaes 0.600 (by 1.400, 3.3x)" in lines
    assert "Representation, with RL: not all recorded" in lines
    assert "Optimizer, with neural: **linear cmaes** 0.600 against mlp ppo -1.000 (by 1.600)" in lines
    assert "100,000: linear cmaes (0.600); 200,000: mlp ppo (0.900); 500,000: mlp ppo (0.900); 1,000,000: BSR cmaes" in lines


def test_the_study_runs_again_longer_what_was_still_rising_and_reports_the_rest_as_standing_in(tmp_path):
    """More budget where a curve is still rising: a method whose best so far rose over 10 % in the
    budget's second half runs again at 5x it, unless that costs over 2 CPU hours a run (then its
    result is a lower bound, ‡); one that had stopped rising stands in with its runs (†)."""
    methods, report = _rl_study("_methods"), _rl_study("_report")
    env_id, short, long = "BSR/RexWalk-v0", 2_000_000, 10_000_000

    def write(label, steps, best, cpu, budget=short):
        for seed in range(3):
            path = methods.record_of(tmp_path, env_id, label, seed, budget)
            path.parent.mkdir(parents=True, exist_ok=True)
            history = {"index": list(range(len(steps))), "best": best, "elapsed": [cpu] * len(steps),
                       "steps": steps, "cpu": [cpu] * len(steps)}
            path.write_text(json.dumps({"replayable": best[-1], "history": history}))

    write("BSR cmaes", [1_000, 900_000, 1_900_000], [0.1, 1.0, 2.0], 100.0)  # rising, cheap: runs again
    write("mlp ppo", [1_000, 100_000], [0.5, 1.0], 600.0)  # flat since 100,000 steps
    write("mlp sac", [1_000, 900_000, 1_900_000], [0.1, 0.5, 1.5], 8_000.0)  # rising, but 5 x 8,000 s > 2 h
    assert [report.extended(tmp_path, env_id, label, short, 3) for label in ("BSR cmaes", "mlp ppo", "mlp sac")] == [
        True, False, False]
    assert not report.extended(tmp_path, env_id, "BSR cmaes", short, 4)  # a seed not recorded yet: not decided
    write("BSR cmaes", [1_000, 9_000_000], [0.1, 3.0], 500.0, budget=long)
    report.report(tmp_path, long, 3, base=short)
    table = (tmp_path / f"steps-{long}" / "table.md").read_text()
    assert "| BSR cmaes | BSR | evolution | 3 | 3.000" in table
    assert "| mlp ppo † | neural | RL | 3 | 1.000" in table and "| mlp sac ‡ | neural | RL | 3 | 1.500" in table
    assert "its 2,000,000-step result is a lower bound" in table and "stand in (holding their last value)" in table
    assert "Winner: **BSR cmaes** 3.000 against mlp sac 1.500" in table
    # the overview of every figure marks the stand-ins too, and only the longer runs count as recorded,
    # out of the runs the longer budget has: the seeds of the methods run again (BSR cmaes)
    assert "| BSR cmaes | 3.000 |  |  |" in table and "| mlp sac | 1.500 ‡ |  |  |" in table
    assert "Recorded: 3 of 3 runs" in table


def test_an_ablation_runs_its_method_with_its_env_keywords_and_is_reported_beside_it_not_in_the_verdicts(
        tmp_path, monkeypatch):
    """examples/rl_study.py's ablations (the study's PPO per step with lagged commands): a method again
    with other env keywords, in its own folders and records, reported against its method."""
    study, methods, report = _rl_study(), _rl_study("_methods"), _rl_study("_report")
    for label, (method, env_kwargs, envs) in methods.ABLATIONS.items():
        assert method in methods.METHODS and set(envs) <= set(methods.ENVS) and env_kwargs
        run_on, kwargs = study.target(envs[0], methods.METHODS[method][3])
        gym.make(run_on, **kwargs, **env_kwargs).close()  # keywords its env takes
    WALK = "BSR/RexWalk-v0"  # noqa: N806 (a walk's fitness differs from seed to seed even at 3,000 steps)
    monkeypatch.setitem(methods.ABLATIONS, "BSR cmaes short", ("BSR cmaes", {"n_steps": 400}, (WALK,)))
    out, records = tmp_path / "runs", tmp_path / "records"
    for label in ("BSR cmaes", "BSR cmaes short"):
        study.run((WALK, label, 0, 3000, str(out), str(records)))
    config = json.loads((study.folder_of(out, WALK, "BSR cmaes short", 0) / "config.json").read_text())
    assert config["env_kwargs"] == {"n_steps": 400}
    ablated = json.loads(study.record_of(records, WALK, "BSR cmaes short", 0, 3000).read_text())
    assert ablated["controller"]["env_kwargs"] == {"n_steps": 400} and ablated["evaluations"] >= 3000 // 400
    env_id, x, env_kwargs = controller_source(str(study.record_of(records, WALK, "BSR cmaes short", 0, 3000)), None)
    env = gym.make(env_id, **env_kwargs)
    env.reset(seed=0)
    assert env.step(x)[1] == ablated["replayable"]
    report.report(records, 3000, 1)
    table = (records / "steps-3000" / "table.md").read_text()
    against = json.loads(study.record_of(records, WALK, "BSR cmaes", 0, 3000).read_text())["replayable"]
    # its row: its seeds, fitness and times, then its method's replayable fitness beside it
    assert (f'| BSR cmaes short | {{"n_steps": 400}} | {report.row([ablated])} | {against:.3f} [{against:.3f}, '
            f'{against:.3f}] |') in table
    verdicts = [line for line in table.splitlines() if line.startswith("- ")]
    assert verdicts and not any("short" in line for line in verdicts)
    assert "Recorded: 2 of " in table
