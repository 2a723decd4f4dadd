"""What a task is: a fitness computed from a simulated trajectory."""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any


class Task(ABC):
    """Scores one simulated motion.

    ``score`` returns the fitness and its named terms (the terms go to ``info``). A motion whose
    simulation diverged is not scored: it gets ``diverged_fitness``, a finite value below every
    fitness the task can give a motion that stayed physical.
    """

    name: str
    terms: tuple[str, ...] = ()  # the names ``score`` returns (NaN in the info of a diverged motion)
    diverged_fitness: float = -1.0
    needs_feet: bool = False  # articulated figures: sample the feet's positions into the trajectory

    @abstractmethod
    def score(self, trajectory: Any) -> tuple[float, dict[str, float]]:
        """(fitness, {term name: value})."""
