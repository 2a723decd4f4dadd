"""The rl study's hyperparameters for an agent, as SB3 takes them: for the benchmarks that time the
study's agents (examples/rl_study_methods.py holds them, examples/rl_study.py's ``made`` builds them)."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))  # the study's modules import each other
from rl_study import made  # noqa: E402
from rl_study_methods import ZOO_PPO, ZOO_SAC  # noqa: E402

ZOO = {"ppo": ZOO_PPO, "sac": ZOO_SAC}


def study_hyperparameters(agent: str) -> dict:
    """``agent`` ("ppo" or "sac"): the study's keywords for ``optimizers.optimize``."""
    return made(ZOO[agent])
