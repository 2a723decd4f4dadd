"""The articulated env's keywords in typed groups (bsr_gym.envs.options): each keyword in one
group, the groups' defaults the env's, a group's keywords the same env as the flat ones, and every
group refusing a bad value by its keyword's name, whichever way it came."""
import dataclasses
import inspect

import gymnasium as gym
import numpy as np
import pytest

import bsr_gym  # noqa: F401
from bsr_gym.envs.articulated import ArticulatedEnv
from bsr_gym.envs.options import ArticulatedOptions, EngineOptions, EpisodeOptions, ScoringOptions
from bsr_gym.scenarios import Push, Scenario


def test_every_keyword_is_in_one_group_with_the_envs_default():
    parameters = inspect.signature(ArticulatedEnv.__init__).parameters
    grouped = [f for kind in ArticulatedOptions.GROUPS.values() for f in dataclasses.fields(kind)]
    assert sorted(f.name for f in grouped) == sorted(set(parameters) - {"self", "character", "task"})
    defaults = ArticulatedOptions().keywords()
    assert defaults == {name: parameters[name].default for name in defaults}


def test_a_groups_keywords_make_the_env_the_flat_keywords_make():
    scenario = Scenario(horizon=1.0, pushes=(Push(time=0.5, velocity=(0.2, 0.0, 0.0)),))
    grouped = {**EpisodeOptions(horizon=1.0, scenarios=[scenario.as_dict()]).keywords(),
               **ScoringOptions(aggregate=0.25).keywords(), **EngineOptions(threads=2).keywords()}
    made = gym.make("BSR/RexWalk-v0", **grouped).unwrapped
    flat = gym.make("BSR/RexWalk-v0", horizon=1.0, scenarios=[scenario], aggregate=0.25, threads=2).unwrapped
    assert made.options == flat.options and made.options.episode.scenarios == (scenario,)  # a dict became a Scenario
    assert made.n_steps == 240 and made.threads == 2 and made.aggregate == 0.25
    x = np.zeros(made.action_space.shape, np.float32)
    assert made.step(x)[1] == flat.step(x)[1]
    assert ArticulatedOptions.of(**made.options.keywords()) == made.options
    twin = gym.make("BSR/RexWalkControl-v1", horizon=2.0).unwrapped  # a twin's keywords reach its one-step env's groups
    assert twin.motion_env.options.episode.horizon == 2.0 and twin.n_steps == 480


@pytest.mark.parametrize("keyword, value, says", [
    ("n_rules", 0, "n_rules must be a positive integer"),
    ("t_per", -1.0, "t_per must be a period > 0"),
    ("controller", 3, "controller must be the name"),
    ("horizon", 0.0, "horizon must be a duration > 0"),
    ("n_steps", 2.5, "n_steps must be a positive integer"),
    ("prelude", "abc", "prelude must be a list of controller vectors"),
    ("scenarios", {"horizon": 1.0}, "scenarios must be a non-empty list"),
    ("task_options", [1], "task_options must be a dict"),
    ("aggregate", "max", "aggregate must be one of mean, min, median"),
    ("threads", 0, "threads must be a positive integer"),
    ("backend", 1, "backend must be an engine's name"),
    ("physics", {"time_step": 0.01}, "physics must be a PhysicsConfig"),
    ("render_mode", "rgb", "render_mode must be one of"),
    ("gui", "yes", "gui must be True or False"),
    ("record_senses", 2, "record_senses must be True or False"),
    ("record_poses", -2, "record_poses must be 0 or a positive number"),
])
@pytest.mark.filterwarnings("ignore:.*not in the possible render_modes")  # gymnasium's own note, before the env refuses it
def test_each_group_refuses_a_bad_value_by_its_keyword(keyword, value, says):
    with pytest.raises(ValueError, match=says):
        ArticulatedOptions.of(**{keyword: value})
    with pytest.raises(ValueError, match=says):  # made flat: the same refusal, before any world is built
        gym.make("BSR/RexWalk-v0", **{keyword: value})


def test_an_unknown_keyword_names_the_valid_ones_and_values_are_normalized():
    with pytest.raises(TypeError, match="unknown env keyword 'horizn'; valid: controller, n_rules, .*horizon"):
        ArticulatedOptions.of(horizn=20.0)
    options = ArticulatedOptions.of(gui=np.bool_(False), record_senses=1, aggregate=1)
    assert options.output.gui is False and options.output.record_senses is True and options.scoring.aggregate == 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.episode.horizon = 3.0  # what an env was made with does not change under it
