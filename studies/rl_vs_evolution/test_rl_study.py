"""The RL-against-evolution study's machinery (rl_study.py and its parts), at tiny budgets.

pytest puts this folder first on ``sys.path`` (its default import mode), so the study's modules
import here as they do when a script of the folder runs.
"""
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import robust_agents
import rl_study
import rl_study_methods
import rl_study_report
from bsr_gym import optimizers
from bsr_gym.sources import controller_source

JUMP = "BSR/MrJelloJump-v0"
HERE = Path(__file__).resolve().parent


def test_a_study_run_leaves_a_record_that_is_its_curve_and_marks_it_done(tmp_path):
    """studies/rl_vs_evolution/rl_study.py: the record of a finished run draws the run's best-so-far curve exactly
    (only the rows where it changes are kept), and a run whose record exists is not run again."""
    study = rl_study
    out, records = tmp_path / "runs", tmp_path / "records"
    job = (JUMP, "BSR cmaes", 0, 6000, str(out), str(records))
    record = Path(study.run(job))
    assert record == study.record_of(records, JUMP, "BSR cmaes", 0, 6000) and record.is_file()
    full = optimizers.load_history(study.folder_of(out, JUMP, "BSR cmaes", 0))
    kept = rl_study_report.history_of(json.loads(record.read_text()))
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
    study = rl_study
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


def test_the_study_report_names_the_winner_of_each_comparison_and_the_leader_at_each_budget():
    """studies/rl_vs_evolution/rl_study.py's verdict reads only records: the 2 x 2 cells by mean replayable fitness,
    and the best-so-far leader at each budget (which changes when a slow starter overtakes)."""
    report = rl_study_report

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
    methods, report = rl_study_methods, rl_study_report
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
    """studies/rl_vs_evolution/rl_study.py's ablations (the study's PPO per step with lagged commands): a method again
    with other env keywords, in its own folders and records, reported against its method."""
    study, methods, report = rl_study, rl_study_methods, rl_study_report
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


def test_the_robust_agents_arms_differ_only_in_their_pushes(tmp_path):
    """studies/rl_vs_evolution/robust_agents.py: both arms' episodes last 10 s from the nominal start's scenario,
    the pushed arm's are drawn from 8 training scenarios (never the held-out seed), and a run
    trains PPO with the study's hyperparameters through the lag on them."""
    from bsr_gym import optimizers
    from bsr_gym.robustness import HELD_OUT_SEED

    arms = robust_agents.arms()
    assert [s["name"] for s in arms["unpushed"]] == ["nominal"] and arms["pushed"][0] == arms["unpushed"][0]
    assert len(arms["pushed"]) == 8 and all(s["pushes"] for s in arms["pushed"][1:])
    assert {s["horizon"] for arm in arms.values() for s in arm} == {10.0}
    assert not any(s["name"].startswith(f"train-{HELD_OUT_SEED}-") for s in arms["pushed"])
    config = optimizers.RunFolder(robust_agents.train("pushed", 0, 3000, tmp_path)).config
    assert [s["name"] for s in config["env_kwargs"]["scenarios"]] == [s["name"] for s in arms["pushed"]]
    assert config["env_kwargs"]["command_tau"] == 0.05 and config["env_kwargs"]["task_options"] == {"fall_penalty": 5.0}
    assert config["hyperparameters"]["n_envs"] == 16 and config["hyperparameters"]["learning_rate"] == 3e-5


def test_robust_agents_refuses_bad_input_in_one_line_and_makes_nothing(tmp_path, refuses):
    """A count below its least or an --out that is a file."""
    out, broken = str(tmp_path / "out"), tmp_path / "a-file"
    broken.write_text("")
    refuses(HERE / "robust_agents.py", ["--steps", "0", "--out", out], "--steps")
    refuses(HERE / "robust_agents.py", ["--jobs", "-1", "--out", out], "--jobs")
    refuses(HERE / "robust_agents.py", ["--out", str(broken)], "is a file")
    assert not (tmp_path / "out").exists()
