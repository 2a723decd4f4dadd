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

    def running(self) -> RunningScore | None:
        """A fresh scorer of one motion as it is simulated, or None (then a per-step twin
        scores the whole trajectory so far at every control step, O(samples) a step)."""
        return None


class RunningScore(ABC):
    """A task's :meth:`Task.score` of one motion as it grows, reading each sample once.

    A per-step twin asks for the score of its motion every control step. A running score
    keeps what the task needs from the samples read so far, with the same numpy operations as
    ``score``, so it gives the same floats (tested for every task that has one).
    """

    @abstractmethod
    def score(self, motion: Any) -> tuple[float, dict[str, float]]:
        """The task's (fitness, terms) of ``motion`` so far; samples not read yet are read now."""
