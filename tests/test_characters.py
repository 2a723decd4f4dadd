"""Characters as files: the shipped ones, a third-party figure defined here, URDF robots, bad files."""
import copy
import json
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bsr_gym  # noqa: F401  (registers the BSR/* ids)
from bsr_gym.characters import (ArticulatedSpec, CharacterFileError, MassSpringSpec, UrdfSpec, character_names,
                                load_character, spec_to_dict, write_character)
from bsr_gym.characters.mass_spring import box_lattice
from bsr_gym.envs.articulated import ArticulatedEnv
from bsr_gym.envs.mr_jello import MassSpringEnv
from bsr_gym.optimizers import optimize

# A third-party figure nobody shipped: a three-legged stool of 7 rods, written in the test as a user would.
STOOL = {
    "format": "bsr-gym-character", "version": 1, "kind": "articulated", "name": "Stool",
    "rods": [
        {"name": "seat", "parent": None, "start": [0.15, 0.0, 0.42], "end": [-0.15, 0.0, 0.42], "mass": 3.0,
         "radius": 0.06},
        *[leg for side, (x, y) in {"front": (0.15, 0.0), "left": (-0.15, 0.12), "right": (-0.15, -0.12)}.items()
          for leg in (
              {"name": f"{side}_thigh", "parent": "seat", "start": [x, y, 0.42], "end": [x, y, 0.22], "mass": 0.5,
               "max_torque": 15.0},
              {"name": f"{side}_shin", "parent": f"{side}_thigh", "start": [x, y, 0.22], "end": [x, y, 0.02],
               "mass": 0.3, "max_torque": 10.0, "contacts": [1.0], "feet": [1.0]})],
    ],
}


def test_every_shipped_character_reads_and_writes_back_exactly(tmp_path):
    assert {"bob", "cujo", "rex", "mr_jello", "worm", "unitree_a1", "laikago", "mini_cheetah"} <= set(character_names())
    for name in character_names():
        spec = load_character(name)
        path = tmp_path / f"{name}.json"
        write_character(spec, path)
        again = load_character(str(path))
        assert json.dumps(spec_to_dict(again)) == json.dumps(spec_to_dict(spec)), name


def test_genome_sizes_follow_from_the_figure():
    stool = load_character(STOOL)
    assert isinstance(stool, ArticulatedSpec) and stool.n_angles == 12 and stool.foot_indices == [0, 1, 2]
    assert ArticulatedEnv(STOOL, "walk").action_space.shape == (2 * 4 * 7 - 1,)  # 2CN - 1 with C = 4 rules
    # sensor BSR: 10 rules x (2 x senses + angles); senses = 10 + 2 per contact + 1 per angle
    assert ArticulatedEnv(STOOL, "walk", controller="sensor").action_space.shape == (10 * (2 * (10 + 6 + 12) + 12),)
    a1 = load_character("unitree_a1")
    assert isinstance(a1, UrdfSpec) and a1.n_angles == 12 and len(a1.feet) == 4
    assert ArticulatedEnv("unitree_a1", "walk").action_space.shape == (4 * (1 + 12 + 1) - 1,)
    worm = load_character("worm")
    assert isinstance(worm, MassSpringSpec) and len(worm.nodes) == 16 and worm.n_springs == 60
    assert gym.make("BSR/WormCrawl-v0").action_space.shape == (10 * (1 + 60),)


def test_a_third_party_figure_runs_through_gym_make_check_env_and_a_search(tmp_path):
    env = gym.make("BSR/RexWalk-v0", character=STOOL)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.character.name == "Stool"
    path = tmp_path / "stool.json"
    path.write_text(json.dumps(STOOL))
    result = optimize("BSR/RexWalk-v0", "shc", budget=12, seed=1, workers=1,
                      env_kwargs={"character": str(path), "n_steps": 240})
    assert len(result.history) == 12 and np.isfinite(result.history["fitness"]).all()
    # the best is what the env scores for it again: the file is the figure, not a copy of Rex
    fitness, _ = ArticulatedEnv(str(path), "walk", n_steps=240).evaluate(result.best_x)
    assert fitness == result.best_fitness


def test_a_third_party_lattice_and_the_task_that_needs_feet(tmp_path):
    nodes, springs, kinds = box_lattice((3, 2, 2), 0.2)
    lattice = MassSpringSpec("Brick", nodes, springs, kinds, 0.2, 0.02, 50.0, 1.0, 50.0, 1.0, 0.2, 0.1, 0.8, side=0.2)
    write_character(lattice, tmp_path / "brick.json")
    env = gym.make("BSR/MrJelloShuffle-v0", character=str(tmp_path / "brick.json"))
    check_env(env.unwrapped, skip_render_check=True)
    assert env.action_space.shape == (10 * (1 + len(springs)),)
    no_feet = copy.deepcopy(STOOL)
    for rod in no_feet["rods"]:
        rod.pop("feet", None)
    with pytest.raises(ValueError, match="counts footfalls and Stool has no feet"):
        ArticulatedEnv(no_feet, "biped_walk")
    ArticulatedEnv(no_feet, "biped_walk", task_options={"step_bonus": 0.0})  # a task without footfalls takes it


@pytest.mark.parametrize("name", ["unitree_a1", "laikago", "mini_cheetah"])
def test_urdf_robots_stand_in_their_rest_pose_and_repeat_bit_for_bit(name):
    env = ArticulatedEnv(name, "walk", n_steps=480)
    rest = env.character.rest_angles
    trajectory = env.play_policy(lambda i, q, body: rest)
    assert not trajectory.fell
    assert trajectory.root_position[-1, 2] > 0.9 * trajectory.root_position[0, 2]  # held up by its motors
    assert np.abs(trajectory.com[-1, :2] - trajectory.com[0, :2]).max() < 0.05
    x = np.random.default_rng(0).uniform(-1, 1, env.action_space.shape)
    first, _ = env.evaluate(x)
    env.evaluate(-x)
    assert env.evaluate(x)[0] == first == ArticulatedEnv(name, "walk", n_steps=480).evaluate(x)[0]
    assert pickle.loads(pickle.dumps(env.character)) == env.character
    # the sensor controller reads a robot's senses: its feet are its contact points
    sensing = ArticulatedEnv(name, "walk", controller="sensor", n_steps=120, record_senses=True)
    fitness, info = sensing.evaluate(np.random.default_rng(1).uniform(-1, 1, sensing.action_space.shape))
    assert np.isfinite(fitness) and info["senses"].shape[1] == 10 + 2 * 4 + 12


def _broken(change):
    data = copy.deepcopy(STOOL)
    change(data)
    return data


@pytest.mark.parametrize("data, message", [
    ([1, 2], r"unknown character \[1, 2\]; shipped: bob"),
    (_broken(lambda d: d.update(format="gltf")), "field 'format' must be 'bsr-gym-character'"),
    (_broken(lambda d: d.update(version=2)), "field 'version' must be 1"),
    (_broken(lambda d: d.update(kind="soft")), "field 'kind' must be one of"),
    (_broken(lambda d: d.update(colour="red")), "unknown field 'colour'; the fields of ArticulatedSpec are"),
    (_broken(lambda d: d.pop("rods")), "missing field 'rods'"),
    (_broken(lambda d: d["rods"][1].update(mass="heavy")), r"rods\[1\]: field 'mass' must be a number"),
    (_broken(lambda d: d["rods"][1].update(start=[0.1, 0.2])), r"rods\[1\]: field 'start' must be a list of 3"),
    (_broken(lambda d: d["rods"][1].update(parent="tail")), "rod 'front_thigh' must come after its parent 'tail'"),
    (_broken(lambda d: d["rods"][2].update(feet=[0.5])), "feet \\[0.5\\] must be among its contacts"),
    (_broken(lambda d: d["rods"][1].update(axes=["y", "w"])), "axes must be two different of"),
    (_broken(lambda d: d["rods"][1].update(mass=float("nan"))), "field 'mass' must be a number, got NaN"),
    ({"format": "bsr-gym-character", "version": 1, "kind": "urdf", "name": "R", "urdf": "nowhere.urdf"},
     "field 'urdf': no file 'nowhere.urdf'"),
    ({"format": "bsr-gym-character", "version": 1, "kind": "urdf", "name": "R", "urdf": "a1/a1.urdf",
      "feet": ["paw"]}, "foot 'paw' is not a link of"),
    ({"format": "bsr-gym-character", "version": 1, "kind": "urdf", "name": "R", "urdf": "laikago/laikago_toes_zup.urdf"},
     "joint 'FR_hip_motor_2_chassis_joint' has no limits in the URDF; give them in 'limits'"),
    ({"format": "bsr-gym-character", "version": 1, "kind": "urdf", "name": "R", "urdf": "a1/a1.urdf",
      "rest": {"*_knee": 1.0}}, "rest key '\\*_knee' matches no revolute joint"),
    ({"format": "bsr-gym-character", "version": 1, "kind": "mass_spring", "name": "M", "nodes": [[0, 0, 0], [1, 0, 0]],
      "springs": [[0, 2]], "spring_kinds": ["edge"], "mass": 1, "radius": 0.1, "edge_stiffness": 1, "edge_damping": 1,
      "cross_stiffness": 1, "cross_damping": 1, "rest_range": 0.2, "actuation_tau": 0.1, "friction": 0.8, "side": 1},
     "spring 0 joins nodes 0 and 2; nodes are 0..1"),
])
def test_a_bad_character_gets_one_error_naming_the_field(data, message):
    with pytest.raises(CharacterFileError, match=message):
        load_character(data)


def test_bad_files_and_names_on_disk(tmp_path):
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "bsr-gym-character",')
    with pytest.raises(CharacterFileError, match=r"broken.json: not JSON \(.* at line 1"):
        load_character(str(broken))
    with pytest.raises(CharacterFileError, match="missing.json: cannot read the character file"):
        load_character(str(tmp_path / "missing.json"))
    with pytest.raises(CharacterFileError, match="unknown character 'rover'; shipped: bob, cujo"):
        gym.make("BSR/RexWalk-v0", character="rover")
    with pytest.raises(CharacterFileError, match="'Worm' is of kind 'mass_spring'; this env takes kind 'articulated' or 'urdf'"):
        gym.make("BSR/RexWalk-v0", character="worm")
    with pytest.raises(CharacterFileError, match="'Rex' is of kind 'articulated'; this env takes kind 'mass_spring'"):
        MassSpringEnv(character="rex")


def test_the_command_line_names_a_bad_character_file_in_one_line(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    (tmp_path / "bad.json").write_text(json.dumps(_broken(lambda d: d["rods"][0].update(mass="heavy"))))
    bsr_gym_command = str(Path(sys.executable).parent / "bsr-gym")
    out = subprocess.run([bsr_gym_command, "train", "BSR/RexWalk-v0", "--env-kwarg", "character=bad.json", "--budget", "2",
                          "--workers", "1", "--out", "run"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and out.stderr.strip().splitlines() == [
        "bsr-gym: error: bad.json: rods[0]: field 'mass' must be a number, got \"heavy\""]
    assert not (tmp_path / "run").exists()  # nothing half-built
