"""What a run returns, whichever driver ran it (searches in :mod:`driver`, per-step agents in :mod:`per_step`)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Result:
    """What a run found, and every evaluation it made on the way."""

    env_id: str
    optimizer: str
    seed: int
    budget: int
    best_x: np.ndarray
    best_fitness: float
    best_info: dict
    controller: Any
    history: np.ndarray  # structured: index, fitness, best, elapsed (wall s), steps (simulation), cpu (s), each so far
    seconds: float
    retried: int = 0  # evaluations re-run because their worker died
    hyperparameters: dict = field(default_factory=dict)
