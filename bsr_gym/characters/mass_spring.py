"""The data that defines a mass-spring character (no simulation here)."""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class MassSpringSpec:
    """A lattice of point masses joined by actuated springs.

    ``nodes`` are the rest positions of the masses (metres, lowest at z = 0 before the contact
    radius is added); ``springs`` are index pairs and ``spring_kinds`` says which of the two
    stiffness/damping pairs each uses ("edge" or "cross"). Rest lengths are commanded within
    ``natural * (1 ± rest_range)`` and follow their targets with time constant ``actuation_tau``.
    """

    name: str
    nodes: np.ndarray
    springs: tuple[tuple[int, int], ...]
    spring_kinds: tuple[str, ...]
    mass: float  # of each point mass, kg
    radius: float  # contact sphere of each point mass, m
    edge_stiffness: float  # N/m
    edge_damping: float  # N s/m
    cross_stiffness: float
    cross_damping: float
    rest_range: float  # allowed relative change of a rest length
    actuation_tau: float  # s, first-order lag of rest lengths toward their targets
    friction: float  # Coulomb coefficient of the masses
    side: float = field(default=0.0)  # characteristic length used by tasks, m

    @property
    def n_springs(self) -> int:
        return len(self.springs)

    @property
    def natural_lengths(self) -> np.ndarray:
        a, b = np.array(self.springs).T
        return np.linalg.norm(self.nodes[b] - self.nodes[a], axis=1)

    def per_spring(self, edge_value: float, cross_value: float) -> np.ndarray:
        return np.where(np.array(self.spring_kinds) == "edge", edge_value, cross_value)


def cube_lattice(side: float) -> tuple[np.ndarray, tuple, tuple]:
    """The 8 corners of a cube, its 12 edges and its 12 face diagonals (paper, Figure 5)."""
    nodes = np.array(list(itertools.product((0.0, 1.0), repeat=3))) * side
    springs, kinds = [], []
    for i, j in itertools.combinations(range(8), 2):
        differing_axes = int(np.count_nonzero(nodes[i] != nodes[j]))
        if differing_axes in (1, 2):  # 1: an edge, 2: a face diagonal, 3: a body diagonal (none)
            springs.append((i, j))
            kinds.append("edge" if differing_axes == 1 else "cross")
    return nodes, tuple(springs), tuple(kinds)
