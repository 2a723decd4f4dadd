"""Workers, Ray, dying workers, run folders that survive kill -9, and the bsr-gym command."""
import json
import os
import time

import numpy as np
import pytest

from bsr_gym import optimizers
from bsr_gym.optimizers.evaluation import ProcessEvaluator, SerialEvaluator

from .conftest import evaluate_killing_a_worker
from . import cli_process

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


def _train_args(out, budget=160, extra=(), every=20, optimizer="sa"):
    return ["train", JUMP, "--optimizer", optimizer, "--budget", str(budget), "--seed", "3", "--workers", "1", "--out",
            str(out), "--checkpoint-every", str(every), "--quiet", "--no-media", "--env-kwarg", "n_steps=120", *extra]


@pytest.mark.parametrize("optimizer", ["sa", "ppo"])  # a pickled search; an SB3 agent, resumed by replay
def test_resume_after_kill_9_ends_like_the_uninterrupted_run(tmp_path, optimizer):
    reference = optimizers.optimize(JUMP, optimizer, budget=160, seed=3, workers=1, env_kwargs=CHEAP)
    out = tmp_path / "run"
    process = cli_process.start(*_train_args(out, every=50, optimizer=optimizer))
    deadline = time.time() + 120
    while time.time() < deadline:  # past a checkpoint, with rows evaluated after it: those must not count twice
        status, history = out / "status.json", out / "history.csv"
        if status.exists() and (done := json.loads(status.read_text())["done"]) >= 50 \
                and len(history.read_text().splitlines()) - 1 >= done + 5:
            break
        time.sleep(0.01)
    process.kill()
    process.communicate()
    status = json.loads((out / "status.json").read_text())
    assert not status["finished"], "the run finished before it could be killed; make it longer"
    checkpointed = optimizers.RunFolder(out).checkpoint()["done"]
    before = optimizers.RunFolder(out).history()
    assert len(before) > checkpointed  # rows after the checkpoint were written: the resume must drop them
    cli_process.bsr_gym("train", "--resume", "--out", out, "--quiet", "--no-media", "--workers", "1", check=True)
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
    return cli_process.bsr_gym(*args, check=check)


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


