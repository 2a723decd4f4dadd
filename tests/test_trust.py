"""Safe to open: crafted files never run code, writes never leave their folder, bad files are one line.

Every loader of a file bsr-gym reads from a folder it is given is fed a crafted pickle whose
loading would create a marker file; the marker must never appear. The readers themselves are
fuzzed with Hypothesis: whatever the bytes, a reader returns data or raises ValueError.
"""
from __future__ import annotations

import base64
import io
import json
import os
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bsr_gym import optimizers
from bsr_gym.optimizers import saved_state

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
    return subprocess.run([sys.executable, "-m", "bsr_gym.cli", *args], capture_output=True, text=True, timeout=600,
                          cwd=cwd)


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
    from bsr_gym.optimizers.twin_episodes import policy_return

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
    from bsr_gym.optimizers.twin_episodes import policy_return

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


# -- the readers, fuzzed ----------------------------------------------------------------------------

JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
                    max_leaves=20)
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@FUZZ
@given(st.binary(max_size=300) | JSON.map(lambda v: json.dumps(v).encode()))
def test_json_is_data_or_a_value_error(raw):
    from bsr_gym.inputs import parse_json

    try:
        parse_json(raw, "fuzz")
    except ValueError:
        pass


@FUZZ
@given(st.binary(max_size=400))
def test_a_state_file_is_data_or_a_value_error(raw):
    try:
        saved_state.loads(raw)
    except ValueError:
        pass


@FUZZ
@given(JSON)
def test_a_controller_vector_is_finite_real_numbers_or_a_value_error(value):
    from bsr_gym.inputs import real_vector

    try:
        vector = real_vector(value, "fuzz")
    except ValueError:
        return
    assert vector.dtype == float and vector.ndim == 1 and np.isfinite(vector).all()


@FUZZ
@given(field=st.sampled_from(["mass", "radius", "start", "end", "axes", "max_torque", "contacts", "theta_limits"]),
       rod=st.integers(0, 10), value=JSON | st.floats(allow_nan=True, allow_infinity=True))
def test_a_character_with_any_field_changed_is_a_figure_or_one_clear_error(field, rod, value):
    from bsr_gym.characters.files import CharacterFileError, read_character

    data = spec_from_dict_source()
    data["rods"][rod][field] = value
    try:
        spec = read_character(data)
    except CharacterFileError as error:
        assert "rods[" in str(error) or "Rex" in str(error)
        return
    assert spec.rods[rod].mass > 0 and spec.rods[rod].radius > 0  # a figure after all: its quantities checked


def spec_from_dict_source() -> dict:
    from bsr_gym.characters import files

    return json.loads((Path(files.__file__).parent / "data" / "rex.json").read_text())


@FUZZ
@given(raw=st.binary(max_size=200) | JSON.map(lambda v: json.dumps(v).encode()))
def test_a_controller_file_is_a_controller_or_a_value_error(tmp_path, raw):
    from bsr_gym.sources import controller_source

    path = tmp_path / "fuzz.json"
    path.write_bytes(raw)
    try:
        controller_source(str(path), JUMP)
    except ValueError:
        pass


# -- character files: physical ranges, structure, encodings ---------------------------------------

@pytest.mark.parametrize("change, says", [
    (lambda d: d["rods"].__setitem__(slice(1, None), []), "'rods' must hold 2 to 64 entries, got 1"),
    (lambda d: d["rods"][1].__setitem__("axes", ["xy", "z"]), "axes must be two different"),
    (lambda d: d.__setitem__("contact_radius", -0.01), "'contact_radius' must be within [0.0001, 1]"),
    (lambda d: d["rods"][1].__setitem__("end", [1e300, 0, 0]), "'end' must be within [-100, 100]"),
    (lambda d: d.__setitem__("friction", -5), "'friction' must be within [0, 10], got -5"),
    (lambda d: d.__setitem__("saturation", 0), "'saturation' must be within"),
    (lambda d: d.__setitem__("damping_time", -1), "'damping_time' must be within [0, 10]"),
    (lambda d: d["rods"][0].__setitem__("mass", 1e300), "'mass' must be within [0.0001, 10000]"),
    (lambda d: d.__setitem__("rods", d["rods"] * 1000), "'rods' must hold 2 to 64 entries, got 11000"),
])
def test_a_bad_character_file_is_one_clear_error(tmp_path, change, says):
    data = spec_from_dict_source()
    change(data)
    path = tmp_path / "figure.json"
    path.write_text(json.dumps(data))
    one_line_refusal(cli("train", "BSR/RexWalk-v0", "--env-kwarg", f"character={path}", "--budget", "1"), says)


def test_a_character_file_that_is_not_utf8_or_too_deep_is_one_clear_error(tmp_path):
    path = tmp_path / "figure.json"
    path.write_bytes(b'{"name": "\xff"}')
    one_line_refusal(cli("train", "BSR/RexWalk-v0", "--env-kwarg", f"character={path}", "--budget", "1"), "not UTF-8")
    path.write_text("[" * 100_000 + "]" * 100_000)
    one_line_refusal(cli("train", "BSR/RexWalk-v0", "--env-kwarg", f"character={path}", "--budget", "1"),
                     "nested more than 64 deep")


def test_a_mass_spring_figure_needs_springs_and_positive_physics(tmp_path):
    from bsr_gym.characters import files

    data = json.loads((Path(files.__file__).parent / "data" / "mr_jello.json").read_text())
    for field, value, says in (("springs", [], "'springs' must hold 1 to 4096"),
                               ("edge_damping", -1.0, "'edge_damping' must be within [0, 100000]"),
                               ("mass", float("1e300"), "'mass' must be within")):
        changed = {**data, field: value, **({"spring_kinds": []} if field == "springs" else {})}
        with pytest.raises(files.CharacterFileError, match=says.replace("[", r"\[")):
            files.read_character(changed)


def test_a_urdf_that_names_a_file_outside_its_folder_is_refused(tmp_path):
    pytest.importorskip("pybullet")
    import pybullet_data

    from bsr_gym.characters.files import CharacterFileError, read_character

    source = Path(pybullet_data.getDataPath()) / "a1"
    robot = tmp_path / "a1"
    shutil.copytree(source, robot)
    urdf = (robot / "a1.urdf").read_text()
    (robot / "a1.urdf").write_text(urdf.replace('filename="meshes/trunk.obj"', 'filename="/etc/passwd"', 1))
    character = json.loads((Path(read_character.__globals__["__file__"]).parent / "data" / "unitree_a1.json").read_text())
    character["urdf"] = str(robot / "a1.urdf")
    with pytest.raises(CharacterFileError, match="names the file '/etc/passwd' outside its folder"):
        read_character(character)
    (robot / "a1.urdf").write_text(urdf.replace('filename="meshes/trunk.obj"', 'filename="../../x.obj"', 1))
    with pytest.raises(CharacterFileError, match="outside its folder"):
        read_character(character)


# -- actions and vectors --------------------------------------------------------------------------

@pytest.mark.parametrize("action", [np.zeros(250, complex), np.zeros(250, bool), np.array(["0"] * 250)])
def test_an_action_of_complex_booleans_or_strings_is_refused(jello, action):
    with pytest.raises(ValueError, match="cannot convert it to floats"):
        jello.step(action)


@pytest.mark.parametrize("content, says", [
    ("[1, 2, NaN]", "is finite; entry 2 is nan"),
    ('{"x": {"a": 1}}', "a list of numbers"),
    ("[[0.0, 0.0], [0.0, 0.0]]", "a list of numbers"),
    ('{"env_id": "CartPole-v1", "x": [0.0]}', "'CartPole-v1' is not a bsr-gym env"),
    ('{"env_id": "BSR/MrJelloJump-v0", "env_kwargs": {"gui": true}, "x": [0.0]}', "'gui' cannot come from a file"),
    ('{"env_id": "BSR/MrJelloJump-v0", "env_kwargs": {"wings": 2}, "x": [0.0]}', "'wings'"),
    ("[1, 2, 3]", "shape (250,)"),
])
def test_a_bad_vector_file_given_to_replay_is_one_line(tmp_path, content, says):
    path = tmp_path / "x.json"
    path.write_text(content)
    one_line_refusal(cli("replay", str(path), "--env", JUMP, "--no-video"), says)


@pytest.mark.parametrize("array, says", [(np.zeros(250, complex), "real numbers"), (np.zeros((2, 250)), "one row"),
                                         (np.array([{}], dtype=object), "allow_pickle=False")])
def test_a_bad_npy_vector_is_one_line(tmp_path, array, says):
    path = tmp_path / "x.npy"
    np.save(path, array, allow_pickle=True)
    one_line_refusal(cli("replay", str(path), "--env", JUMP, "--no-video"), says)
    np.savez(tmp_path / "y.npz", a=np.zeros(250))
    os.replace(tmp_path / "y.npz", path)
    one_line_refusal(cli("replay", str(path), "--env", JUMP, "--no-video"), "an .npz archive")


# -- plug-ins that cannot load ---------------------------------------------------------------------

def test_a_broken_plugin_is_one_warning_and_the_rest_keep_working(tmp_path):
    dist = tmp_path / "broken_plugins-0.1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugins\nVersion: 0.1.0\n")
    (dist / "entry_points.txt").write_text("[bsr_gym.optimizers]\nmissing = no_such_module:Thing\n"
                                           "misnamed = misnamed_plugin:Climber\n")
    (tmp_path / "misnamed_plugin.py").write_text(
        "from bsr_gym.optimizers.hill_climbing import StochasticHillClimbing\n"
        "class Climber(StochasticHillClimbing):\n    name = 'another-name'\n")
    environment = {**os.environ, "PYTHONPATH": str(tmp_path)}
    listed = subprocess.run([sys.executable, "-m", "bsr_gym.cli", "list"], capture_output=True, text=True,
                            env=environment, timeout=300)
    assert listed.returncode == 0 and "BSR/RexWalk-v0" in listed.stdout, listed.stderr
    warnings = listed.stderr.strip().splitlines()
    assert len(warnings) == 2 and "Traceback" not in listed.stderr, listed.stderr
    assert "'missing'" in warnings[0] + warnings[1] and "name must be its class's name" in listed.stderr
    code = ("from bsr_gym import optimizers\n"
            "r = optimizers.optimize('BSR/MrJelloJump-v0', 'shc', budget=2, workers=1, env_kwargs={'n_steps': 60})\n"
            "print(len(r.history), sorted(optimizers.base.skipped_plugins()))")
    searched = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment, timeout=300)
    assert searched.returncode == 0, searched.stderr
    assert searched.stdout.strip() == "2 ['misnamed', 'missing']"


# -- the 3D page ---------------------------------------------------------------------------------

@pytest.mark.parametrize("label", ["<!--<script>", "</script><script>alert(1)</script>", "a & b \u2028"])
def test_the_3d_page_embeds_any_label_as_data(label):
    from bsr_gym.viewer.html import json_for_script, viewer_html

    page = viewer_html({"title": label, "segments": [{"label": label}]})
    script = page[page.index("window.bsrViewer.load("):]
    assert "<!--" not in script and "<script" not in script.lower() and script.count("</script>") == 1
    assert json.loads(json_for_script({"label": label})) == {"label": label}
    assert f"<title>{label}" not in page
