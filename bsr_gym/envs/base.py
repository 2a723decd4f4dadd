"""The one-step env contract shared by every BSR env (docs/envs.md)."""
from __future__ import annotations

from abc import abstractmethod
from typing import Any

import gymnasium as gym
import numpy as np

from bsr_gym.controllers.genome import Genome


class BSREnv(gym.Env):
    """A whole motion per step: the action is a controller, the reward its fitness.

    Subclasses set ``self.genome`` and implement :meth:`evaluate`. This class owns what every env
    shares: the spaces, input validation, and the one-step episode.
    """

    metadata = {"render_modes": []}
    env_name = "BSR env"

    def __init__(self, genome: Genome) -> None:
        self.genome = genome
        self.action_space = gym.spaces.Box(-1.0, 1.0, (genome.size,), np.float32)
        # The observation carries nothing: a one-step episode is decided by the action alone.
        self.observation_space = gym.spaces.Box(0.0, 1.0, (1,), np.float32)
        self._observation = np.zeros(1, np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        return self._observation.copy(), {}

    def step(self, action):
        """Evaluate one controller; may be called again without ``reset`` (each step starts afresh)."""
        fitness, info = self.evaluate(self.validate(action))
        return self._observation.copy(), fitness, True, False, info

    def validate(self, action: Any) -> np.ndarray:
        """The action as float64 in [-1, 1]^D, or a ValueError naming what is wrong."""
        expected = f"a finite array of shape ({self.genome.size},) in [-1, 1]"
        name = self.spec.id if self.spec is not None else self.env_name
        try:
            vector = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{name}: action must be {expected}; cannot convert it to floats ({error})") from None
        if vector.shape != (self.genome.size,):
            raise ValueError(f"{name}: action must be {expected}; got shape {vector.shape}")
        bad = np.flatnonzero(~np.isfinite(vector))
        if bad.size:
            shown = ", ".join(f"[{i}]={vector[i]}" for i in bad[:8]) + (" ..." if bad.size > 8 else "")
            raise ValueError(f"{name}: action must be {expected}; {bad.size} non-finite entries: {shown}")
        return np.clip(vector, -1.0, 1.0)

    @abstractmethod
    def evaluate(self, vector: np.ndarray) -> tuple[float, dict[str, Any]]:
        """Simulate the controller ``vector`` (already valid) and return (fitness, info)."""
