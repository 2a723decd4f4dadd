"""Bad files are one clear line: the readers fuzzed with Hypothesis (whatever the bytes, data or a
ValueError), character files held to their physical ranges, vectors and actions of real numbers,
broken plug-ins skipped, and the 3D page's data embedded safely."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bsr_gym.optimizers import saved_state
from tests.test_trust import JUMP, cli, one_line_refusal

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
        "from bsr_gym.optimizers.searches.hill_climbing import StochasticHillClimbing\n"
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
