"""Safe to open a run folder: crafted files never run code, and writes never leave the folder.

Every loader of a file bsr-gym reads from a folder it is given is fed a crafted pickle whose
loading would create a marker file; the marker must never appear. (The readers of single files,
fuzzed, and the refusals of bad ones: tests/test_trust_inputs.py.)
"""
from __future__ import annotations

import base64
import io
import json
import pickle
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from bsr_gym import optimizers
from bsr_gym.optimizers import saved_state

from . import cli_process

JUMP = "BSR/MrJelloJump-v0"
TWIN = "BSR/MrJelloJumpControl-v0"
CHEAP = {"n_steps": 120}


class Payload:
    """Unpickled, it creates ``path``: the mark of code a file ran when it was opened."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return open, (self.path, "w")


def evil_pickle(marker: Path) -> bytes:
    return pickle.dumps(Payload(marker))


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return cli_process.bsr_gym(*args, cwd=cwd, timeout=120)  # each a refusal or a few evaluations


def one_line_refusal(result: subprocess.CompletedProcess, says: str) -> None:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert says in result.stderr, result.stderr


# -- searches: checkpoints are data ------------------------------------------------------------

@pytest.fixture
def unfinished_search(tmp_path) -> Path:
    """A search stopped after its first checkpoint, as if killed."""
    out = tmp_path / "run"
    optimizers.optimize(JUMP, "sa", budget=40, seed=3, workers=1, env_kwargs=CHEAP, out=out, checkpoint_every=10,
                        callback=lambda opt, h: len(h) < 20)
    (out / "status.json").unlink()
    return out


def test_a_pickled_checkpoint_is_refused_unopened(unfinished_search, tmp_path):
    marker = tmp_path / "marker"
    (unfinished_search / "checkpoint.npz").unlink()
    (unfinished_search / "checkpoint.pkl").write_bytes(evil_pickle(marker))
    result = cli("train", "--resume", "--out", str(unfinished_search), "--quiet", "--no-media")
    one_line_refusal(result, "no longer opens pickles")
    with pytest.raises(ValueError, match="pickle"):
        optimizers.optimize(JUMP, "sa", budget=40, seed=3, workers=1, env_kwargs=CHEAP, out=unfinished_search,
                            resume=True)
    assert not marker.exists()


def test_a_checkpoint_holding_a_pickled_array_is_refused_unopened(unfinished_search, tmp_path):
    marker = tmp_path / "marker"
    state = saved_state.loads((unfinished_search / "checkpoint.npz").read_bytes())
    buffer = io.BytesIO()
    with np.load(unfinished_search / "checkpoint.npz") as npz:
        arrays = {name: npz[name] for name in npz.files}
    arrays["a0"] = np.array([Payload(marker)], dtype=object)  # np.savez pickles object arrays
    np.savez(buffer, **arrays)
    (unfinished_search / "checkpoint.npz").write_bytes(buffer.getvalue())
    assert state["done"] == 20
    result = cli("train", "--resume", "--out", str(unfinished_search), "--quiet", "--no-media")
    one_line_refusal(result, "not a readable bsr-gym checkpoint")
    assert not marker.exists()


def test_a_checkpoint_cannot_set_an_optimizers_methods(unfinished_search):
    """A state is written into an optimizer made by its own constructor; a crafted one that names a
    method (to replace code with data) is refused, and so is one that is no state at all."""
    folder = optimizers.RunFolder(unfinished_search)
    state = folder.checkpoint()
    state["optimizer"]["ask"] = 1
    folder.write_checkpoint({k: v for k, v in state.items() if k != "format"})
    with pytest.raises(ValueError, match="'ask', which is not a data attribute"):
        optimizers.optimize(JUMP, "sa", budget=40, seed=3, workers=1, env_kwargs=CHEAP, out=unfinished_search,
                            resume=True)
    state["optimizer"] = [1, 2]
    folder.write_checkpoint({k: v for k, v in state.items() if k != "format"})
    with pytest.raises(ValueError, match="does not fit sa"):
        optimizers.optimize(JUMP, "sa", budget=40, seed=3, workers=1, env_kwargs=CHEAP, out=unfinished_search,
                            resume=True)


@pytest.mark.parametrize("env_id", [JUMP, "BSR/BobBiped-v0"])  # a sensor genome: its parents' motion records too
@pytest.mark.parametrize("name", ["shc", "sa", "sphc", "sphc-random", "random"])
def test_every_optimizer_state_round_trips_through_data(name, env_id):
    """state_dict -> .npz bytes -> load_state_dict into a new optimizer: the two ask the same next."""
    import gymnasium as gym

    genome = gym.make(env_id).unwrapped.genome
    small = {"sphc": {"initial": 4, "population": 2}, "sphc-random": {"population": 2}}.get(name, {})
    first = optimizers.make(name, genome, seed=5, **small)
    rng = np.random.default_rng(0)
    rules, senses = getattr(genome, "n_rules", 1), getattr(genome, "n_senses", 1)
    for _ in range(6):
        x = first.ask(first.batch_size)
        infos = [{"rules_fired": rng.random(rules) < 0.5, "senses": rng.uniform(-1, 1, (20, senses)),
                  "senses_recorded": 15, "steps": 120} for _ in x]
        first.tell(x, rng.normal(size=len(x)), infos)
    data = saved_state.dumps({"optimizer": first.state_dict()})
    second = optimizers.make(name, genome, seed=5, **small)
    second.load_state_dict(saved_state.loads(data)["optimizer"])
    np.testing.assert_array_equal(second.ask(second.batch_size), first.ask(first.batch_size))
    assert second.best_fitness == first.best_fitness and second.evaluations == first.evaluations


def test_a_generator_shared_by_two_attributes_stays_shared():
    import gymnasium as gym

    genome = gym.make(JUMP).unwrapped.genome
    climber = optimizers.make("shc", genome, seed=1)
    assert climber.mutate.rng is climber.rng
    saved = saved_state.loads(saved_state.dumps({"s": climber.state_dict()}))["s"]
    again = optimizers.make("shc", genome, seed=9)
    again.load_state_dict(saved)
    assert again.mutate.rng is again.rng
    assert again.rng.bit_generator.state == climber.rng.bit_generator.state


# -- per-step agents: weights and statistics only, never SB3's pickles ---------------------------

@pytest.fixture(scope="module")
def agent_runs(tmp_path_factory) -> dict[str, Path]:
    """A finished PPO run with VecNormalize, and one stopped after its first checkpoint."""
    root = tmp_path_factory.mktemp("agents")
    kwargs = dict(steps=1200, seed=0, env_kwargs=CHEAP, normalize=True, n_steps=64, batch_size=64,
                  checkpoint_every=2)
    optimizers.optimize(TWIN, "ppo", out=root / "finished", **kwargs)
    optimizers.optimize(TWIN, "ppo", out=root / "stopped", callback=lambda model, h: len(h) < 5, **kwargs)
    return {"finished": root / "finished", "stopped": root / "stopped"}


def _copy(folder: Path, tmp_path: Path) -> Path:
    copy = tmp_path / folder.name
    shutil.copytree(folder, copy)
    return copy


def _with_evil_data(zip_path: Path, marker: Path) -> None:
    """SB3's zip with its ``data`` entry holding a cloudpickle that SB3's own loader would run."""
    with zipfile.ZipFile(zip_path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(entries["data"])
    data["policy_class"] = {":type:": "<class 'type'>", ":serialized:": base64.b64encode(evil_pickle(marker)).decode()}
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(zip_path, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)


def test_an_agents_replay_and_robustness_read_its_weights_not_its_pickles(agent_runs, tmp_path):
    from bsr_gym.optimizers.agents.twin_episodes import policy_return

    folder = _copy(agent_runs["finished"], tmp_path)
    before = policy_return(folder)
    marker = tmp_path / "marker"
    _with_evil_data(folder / "policy.zip", marker)
    (folder / "vecnormalize.pkl").write_bytes(evil_pickle(marker))  # beside the data file: never opened
    assert policy_return(folder) == before  # the same policy, from its weights and statistics alone
    result = cli("replay", str(folder), "--no-video")
    assert result.returncode == 0, result.stderr
    assert not marker.exists()


def test_a_pickled_policy_weight_file_is_refused(agent_runs, tmp_path):
    from bsr_gym.optimizers.agents.twin_episodes import policy_return

    folder = _copy(agent_runs["finished"], tmp_path)
    marker = tmp_path / "marker"
    with zipfile.ZipFile(folder / "policy.zip") as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    entries["policy.pth"] = evil_pickle(marker)  # torch's weights-only reader refuses what is not tensors
    with zipfile.ZipFile(folder / "policy.zip", "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)
    with pytest.raises(ValueError, match="does not hold the weights"):
        policy_return(folder)
    one_line_refusal(cli("replay", str(folder), "--no-video"), "does not hold the weights")
    assert not marker.exists()


def test_an_older_agents_pickled_statistics_are_refused(agent_runs, tmp_path):
    folder = _copy(agent_runs["finished"], tmp_path)
    marker = tmp_path / "marker"
    (folder / "vecnormalize.npz").unlink()
    (folder / "vecnormalize.pkl").write_bytes(evil_pickle(marker))
    one_line_refusal(cli("replay", str(folder), "--no-video"), "no longer opens pickles")
    assert not marker.exists()


def test_an_agents_resume_reads_no_pickle_and_refuses_a_crafted_state(agent_runs, tmp_path):
    folder = _copy(agent_runs["stopped"], tmp_path)
    marker = tmp_path / "marker"
    files = optimizers.RunFolder(folder).checkpoint()["files"]
    _with_evil_data(folder / files["agent"], marker)
    for stem, name in files.items():  # SB3's pickles beside the data files: never opened
        if stem != "agent":
            (folder / name.replace(".npz", ".pkl")).write_bytes(evil_pickle(marker))
    statistics = folder / files["vecnormalize"]
    statistics.write_bytes(saved_state.dumps({"x": np.zeros(2)}))  # data, but no object's state
    one_line_refusal(cli("train", "--resume", "--out", str(folder), "--quiet", "--no-media"),
                     "holds no object's state")
    assert not marker.exists()


def test_an_agent_resumed_from_its_data_files_learns_as_the_unstopped_run(agent_runs, tmp_path):
    folder = _copy(agent_runs["stopped"], tmp_path)
    result = cli("train", "--resume", "--out", str(folder), "--quiet", "--no-media")
    assert result.returncode == 0, result.stderr
    np.testing.assert_array_equal(optimizers.load_history(folder)["fitness"],
                                  optimizers.load_history(agent_runs["finished"])["fitness"])


# -- writes stay inside the folder ----------------------------------------------------------------

@pytest.mark.parametrize("planted", ["best.json.tmp", "checkpoint.npz.tmp", "history.csv.tmp", "best.json",
                                     "status.json", "lock"])
def test_a_resume_never_writes_through_a_planted_symlink(unfinished_search, tmp_path, planted):
    outside = tmp_path / "outside.json"
    outside.write_text("{}")
    (unfinished_search / planted).unlink(missing_ok=True)
    (unfinished_search / planted).symlink_to(outside)
    result = cli("train", "--resume", "--out", str(unfinished_search), "--quiet", "--no-media")
    if planted == "lock":  # the one file a run opens in place: refused, naming it
        one_line_refusal(result, "is a symbolic link")
    else:
        assert result.returncode == 0, result.stderr
        assert not (unfinished_search / planted).is_symlink() or planted.endswith(".tmp")
    assert outside.read_text() == "{}"


def test_a_resume_that_names_another_env_or_optimizer_is_refused_naming_both(unfinished_search):
    result = cli("train", "BSR/RexWalk-v0", "--resume", "--out", str(unfinished_search), "--quiet")
    one_line_refusal(result, "ENV 'BSR/MrJelloJump-v0', not 'BSR/RexWalk-v0'")
    result = cli("train", "--optimizer", "cmaes", "--seed", "3", "--resume", "--out", str(unfinished_search))
    one_line_refusal(result, "--optimizer 'sa', not 'cmaes'")


def test_a_run_config_asking_for_a_window_is_refused(unfinished_search):
    config = json.loads((unfinished_search / "config.json").read_text())
    config["env_kwargs"]["gui"] = True
    (unfinished_search / "config.json").write_text(json.dumps(config))
    one_line_refusal(cli("train", "--resume", "--out", str(unfinished_search)), "'gui' cannot come from a file")
    one_line_refusal(cli("replay", str(unfinished_search), "--no-video"), "'gui' cannot come from a file")
