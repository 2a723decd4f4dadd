"""A per-step agent's files, read without unpickling anything.

Stable-Baselines3's own loaders unpickle: ``PPO.load`` deserializes the ``data`` entry of its zip
with cloudpickle, and ``VecNormalize.load`` and ``load_replay_buffer`` are pickles. A run folder
may come from anyone, so bsr-gym opens none of them. What it writes and reads instead:

- the agent as SB3's zip (``policy.zip``, ``agent-N.zip``; still loadable by SB3 for a user who
  trusts the file), of which bsr-gym reads only the network weights, through
  ``set_parameters`` (torch's ``weights_only`` loader), into an agent made anew from the run's
  configuration;
- the agent's other state (its step counts, last observation, episode buffer), its replay buffer
  and its observation statistics as data (``.npz`` with pickles refused: optimizers/saved_state.py).
"""
from __future__ import annotations

import copy
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from bsr_gym.optimizers import saved_state
from bsr_gym.optimizers.run_folder import write_atomic, write_via
from bsr_gym.optimizers.agents.sb3 import sb3_agents

# per-step settings that are the driver's, not the agent's (learn_per_step's own keywords)
DRIVER_SETTINGS = ("n_envs", "normalize", "vec_env")
_NOT_STATE = ("observation_space", "action_space")  # made again by the constructor
# what a VecNormalize learns and is set to, apart from the envs it wraps (their number, seeds, options)
NORMALIZER_STATE = ("obs_rms", "ret_rms", "clip_obs", "clip_reward", "gamma", "epsilon", "training", "norm_obs",
                    "norm_reward", "norm_obs_keys", "returns", "old_obs", "old_reward")


def agent_settings(optimizer: str, hyperparameters: dict) -> dict:
    """The keywords the agent ``optimizer`` is made with: its per-step defaults and the run's own."""
    agents = sb3_agents()
    if optimizer not in agents:
        raise ValueError(f"{optimizer!r} is not an SB3 agent; expected one of {sorted(agents)}")
    chosen = {k: v for k, v in hyperparameters.items() if k not in DRIVER_SETTINGS}
    return copy.deepcopy({**agents[optimizer].per_step_defaults, **chosen})  # SB3 edits policy_kwargs in place


def make_agent(optimizer: str, env, seed: int, settings: dict, agent_class: type | None = None):
    """A new agent as a run makes it: ``MlpPolicy`` on ``env``, on the CPU, silent."""
    import stable_baselines3

    agent_class = agent_class or getattr(stable_baselines3, sb3_agents()[optimizer].algorithm)
    return agent_class("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **settings)


def save_agent(model, path: str | os.PathLike) -> None:
    """SB3's zip of ``model`` at ``path``, atomically (its ``save`` writes through a temporary name)."""
    write_via(path, lambda temporary: model.save(temporary))


def load_weights(model, path: str | os.PathLike) -> None:
    """The network weights (and SB3's torch variables: SAC's entropy coefficient) of the SB3 zip at
    ``path`` into ``model``: torch tensors only, never the zip's pickled ``data``."""
    from stable_baselines3.common.save_util import load_from_zip_file, recursive_setattr

    try:
        with warnings.catch_warnings():  # torch warns of pickle protocols before it refuses what is not tensors
            warnings.simplefilter("ignore")
            _, parameters, variables = load_from_zip_file(str(path), device="cpu", load_data=False)
        model.set_parameters(parameters, exact_match=True, device="cpu")
    except Exception as error:  # zipfile, torch's weights-only unpickler and state dicts raise many kinds
        said = str(error).strip().splitlines()[0] if str(error).strip() else ""
        raise ValueError(f"{path} does not hold the weights of this agent ({type(error).__name__}: {said})") from None
    allowed = set(model._get_torch_save_params()[1])
    for name, value in (variables or {}).items():
        if name not in allowed:
            raise ValueError(f"{path} names a torch variable {name!r} this agent does not have")
        if value is not None:
            recursive_setattr(model, f"{name}.data", value.data)


def agent_state(model) -> dict:
    """What SB3 saves of ``model`` beside its weights, as far as it is data (its step counts, last
    observation and episode starts, episode buffer); the rest its constructor makes again."""
    weights, variables = model._get_torch_save_params()  # in the zip: the networks, their optimizers, SAC's entropy
    torch_state = {name.split(".")[0] for name in (*weights, *variables)}
    return saved_state.state_of(model, lenient=True, exclude=(*model._excluded_save_params(), *_NOT_STATE, *torch_state))


def buffer_state(model) -> dict:
    """An off-policy agent's replay buffer (its arrays, position, fullness) as data."""
    return saved_state.state_of(model.replay_buffer, lenient=True, exclude=_NOT_STATE)


def normalizer_state(normalizer) -> dict:
    """SB3's ``VecNormalize`` statistics (running means and variances, clip ranges, returns) as data."""
    others = tuple(name for name in vars(normalizer) if name not in NORMALIZER_STATE)
    return saved_state.state_of(normalizer, lenient=True, exclude=others)


def write_state(path: Path, state: dict) -> None:
    write_atomic(path, saved_state.dumps(state))


def read_state(path: Path) -> saved_state.Saved:
    """An object's state from a file :func:`write_state` wrote; a ValueError naming the file otherwise."""
    try:
        state = saved_state.loads(path.read_bytes())
    except (OSError, ValueError) as error:
        raise ValueError(f"{path} is not a readable bsr-gym state file ({error})") from None
    if not isinstance(state, saved_state.Saved):
        raise ValueError(f"{path} is not a bsr-gym state file: it holds no object's state")
    return state


def restore(obj: Any, path: Path) -> None:
    """:func:`read_state` of ``path`` written into ``obj`` (made anew), a ValueError naming the file if it does not fit."""
    try:
        saved_state.restore(obj, read_state(path))
    except (ValueError, TypeError, AttributeError) as error:
        raise ValueError(f"{path} does not fit this run ({error})") from None


def frozen_normalizer(path_or_state, venv):
    """A ``VecNormalize`` over ``venv`` with the saved statistics, frozen: it normalizes observations
    and leaves rewards as the task gives them."""
    from stable_baselines3.common.vec_env import VecNormalize

    normalizer = VecNormalize(venv)
    if isinstance(path_or_state, (str, os.PathLike)):
        restore(normalizer, Path(path_or_state))
    else:
        saved_state.restore(normalizer, saved_state.loads(saved_state.dumps(path_or_state)))  # a copy: frozen
    normalizer.training, normalizer.norm_reward = False, False
    normalizer.returns = np.zeros(venv.num_envs)  # the learner's returns in flight are its envs', not these
    return normalizer
