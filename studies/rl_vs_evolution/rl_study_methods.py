"""What studies/rl_vs_evolution/rl_study.py compares: the figures, the nine methods with their hyperparameters,
the budget and the rule for more where a curve is still rising, and where a run and its record are."""
from __future__ import annotations

from pathlib import Path

from bsr_gym.optimizers.agents.agent_presets import ZOO_PPO, ZOO_SAC

ENVS = ("BSR/RexWalk-v0", "BSR/MrJelloJump-v0", "BSR/BobBiped-v0")
STEPS = 2_000_000
SEEDS = 3

# the per-step agents' hyperparameters: rl-baselines3-zoo's (bsr_gym.optimizers.agents.agent_presets)
# label -> (representation, optimizer family, optimizer, where it runs, hyperparameters)
METHODS = {
    "BSR cmaes": ("BSR", "evolution", "cmaes", "one-step", {}),
    "BSR sphc": ("BSR", "evolution", "sphc", "one-step", {}),
    "BSR shc": ("BSR", "evolution", "shc", "one-step", {}),
    "BSR sa": ("BSR", "evolution", "sa", "one-step", {}),
    "BSR ppo": ("BSR", "RL", "ppo", "one-step", {}),
    "linear cmaes": ("neural", "evolution", "cmaes", "linear", {}),
    "mlp cmaes": ("neural", "evolution", "cmaes", "mlp", {}),
    "mlp ppo": ("neural", "RL", "ppo", "twin", ZOO_PPO),
    "mlp sac": ("neural", "RL", "sac", "twin", ZOO_SAC),
}
# ablations: a study method again with other env keywords, to test one explanation of its result;
# label -> (the method, its env keywords, the figures). Reported in a table of their own beside the
# method, never in the verdicts: the policy acts through another interface. Per-step RL on Rex diverges
# (its PD targets jump with the exploration noise), so: the neural policy's two optimizers again, the
# commanded angles following its actions with the sensor BSR's lag (0.05 s, bsr_gym.envs.per_step),
# where per-step RL lost
LAG = {"command_tau": 0.05}
LOST = ("BSR/RexWalk-v0", "BSR/BobBiped-v0")
ABLATIONS = {"mlp ppo lagged": ("mlp ppo", LAG, LOST), "linear cmaes lagged": ("linear cmaes", {"twin_kwargs": LAG}, LOST)}
assert not set(ABLATIONS) & set(METHODS)


def method_of(label: str) -> tuple[tuple, dict]:
    """A method's (representation, optimizer family, optimizer, where, hyperparameters) and the env
    keywords it adds (an ablation's; none for the study's methods)."""
    if label in ABLATIONS:
        base, env_kwargs, _ = ABLATIONS[label]
        return METHODS[base], env_kwargs
    return METHODS[label], {}


# the order of a seed's runs: a whole 2 x 2 table first, the paper's searches next, SAC (hours a run) last
RUN_ORDER = ("BSR cmaes", "mlp cmaes", "mlp ppo", "BSR ppo", "linear cmaes", "BSR sphc", "BSR shc", "BSR sa", "mlp sac")
assert sorted(RUN_ORDER) == sorted(METHODS)


def run_order(label: str) -> int:
    """Where a method's runs come among a seed's (an ablation's with its method's)."""
    return RUN_ORDER.index(ABLATIONS[label][0] if label in ABLATIONS else label)

# more where a curve is still rising
RISING = 0.1  # a method whose best so far rose more than this share in the budget's second half is still learning
EXTEND = 5  # a method still rising at the budget runs again, from the start, at 5x it (its own run folders)
EXTEND_CPU_HOURS = 2.0  # unless such a run would cost more than this (SAC: about 16 CPU hours at 10,000,000 steps)


def folder_of(out: Path, env_id: str, label: str, seed: int) -> Path:
    """A run's folder (its checkpoints) under the study's ``--out``."""
    return out / env_id.split("/")[1] / f"{label.replace(' ', '-')}-{seed}"


def record_of(records: Path, env_id: str, label: str, seed: int, steps: int) -> Path:
    """Where a run's record is: by budget, so a smoke-sized run never stands for a full one."""
    return records / f"steps-{steps}" / env_id.split("/")[1] / f"{label.replace(' ', '-')}-{seed}.json"

