"""Tuned hyperparameters for SB3's per-step agents on the twins, as ``optimize()`` takes them.

rl-baselines3-zoo's settings for ``AntBulletEnv-v0`` (``hyperparams/ppo.yml`` and ``sac.yml``,
``<<: *pybullet-defaults``), the nearest PyBullet locomotion task it tunes: the RL study's
agents (studies/rl_vs_evolution/) and the benchmarks that time them use these.
"""
from __future__ import annotations

import json

from bsr_gym.registry import Registry

ZOO_PPO = {"normalize": True, "n_envs": 16, "batch_size": 128, "n_steps": 512, "gamma": 0.99, "gae_lambda": 0.9,
           "n_epochs": 20, "ent_coef": 0.0, "sde_sample_freq": 4, "max_grad_norm": 0.5, "vf_coef": 0.5,
           "learning_rate": 3e-5, "use_sde": True, "clip_range": 0.4,
           "policy_kwargs": {"log_std_init": -1, "ortho_init": False, "activation_fn": "relu",
                             "net_arch": {"pi": [256, 256], "vf": [256, 256]}}}
ZOO_SAC = {"learning_rate": 7.3e-4, "buffer_size": 300_000, "batch_size": 256, "ent_coef": "auto", "gamma": 0.98,
           "tau": 0.02, "train_freq": 8, "gradient_steps": 8, "learning_starts": 10_000, "use_sde": True,
           "policy_kwargs": {"log_std_init": -3, "net_arch": [400, 300]}}
PRESETS = Registry("agent preset", {"ppo": ZOO_PPO, "sac": ZOO_SAC})


def sb3_keywords(hyperparameters: dict) -> dict:
    """A deep copy of ``hyperparameters`` as SB3 takes them: an activation named as JSON keeps it
    (``"relu"``) becomes torch's class."""
    settings = json.loads(json.dumps(hyperparameters))
    kwargs = settings.get("policy_kwargs", {})
    if kwargs.get("activation_fn") == "relu":
        import torch

        kwargs["activation_fn"] = torch.nn.ReLU
    return settings


def zoo_hyperparameters(agent: str) -> dict:
    """The zoo's settings for ``agent`` (``"ppo"`` or ``"sac"``), as ``optimize()`` takes them."""
    return sb3_keywords(PRESETS.lookup(agent))
