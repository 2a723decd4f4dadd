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
    description: str = ""

    def __post_init__(self) -> None:
        nodes = np.asarray(self.nodes)
        if nodes.ndim != 2 or nodes.shape[1] != 3 or len(nodes) < 2:
            raise ValueError(f"{self.name}: nodes must be a list of at least two [x, y, z] points")
        if len(self.spring_kinds) != len(self.springs):
            raise ValueError(f"{self.name}: {len(self.springs)} springs but {len(self.spring_kinds)} spring_kinds")
        for s, ((a, b), kind) in enumerate(zip(self.springs, self.spring_kinds)):
            if not (0 <= a < len(nodes) and 0 <= b < len(nodes)) or a == b:
                raise ValueError(f"{self.name}: spring {s} joins nodes {a} and {b}; nodes are 0..{len(nodes) - 1}, two different")
            if kind not in ("edge", "cross"):
                raise ValueError(f"{self.name}: spring {s} is of kind {kind!r}; kinds are 'edge' and 'cross'")
        for name in ("mass", "radius", "side", "actuation_tau"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{self.name}: {name} must be positive")
        if not 0 < self.rest_range < 1:
            raise ValueError(f"{self.name}: rest_range must be in (0, 1)")
        if abs(float(nodes[:, 2].min())) > 1e-12:
            raise ValueError(f"{self.name}: the lowest node must be at z = 0 (the radius is added), got {nodes[:, 2].min()}")

    @property
    def n_springs(self) -> int:
        return len(self.springs)

    @property
    def natural_lengths(self) -> np.ndarray:
        a, b = np.array(self.springs).T
        return np.linalg.norm(self.nodes[b] - self.nodes[a], axis=1)

    @property
    def extent(self) -> float:
        """The largest side of the lattice's bounding box at rest (m)."""
        return float(np.ptp(np.asarray(self.nodes), axis=0).max())

    def per_spring(self, edge_value: float, cross_value: float) -> np.ndarray:
        return np.where(np.array(self.spring_kinds) == "edge", edge_value, cross_value)

    @property
    def start_positions(self) -> np.ndarray:
        """(P, 3) where the masses start: the nodes lifted by the contact radius, resting on the ground."""
        return np.asarray(self.nodes, float) + np.array([0.0, 0.0, self.radius])

    @property
    def stiffness(self) -> np.ndarray:
        """(S,) each spring's stiffness, N/m (its kind's)."""
        return self.per_spring(self.edge_stiffness, self.cross_stiffness).astype(float)

    @property
    def damping(self) -> np.ndarray:
        """(S,) each spring's damping, N s/m (its kind's)."""
        return self.per_spring(self.edge_damping, self.cross_damping).astype(float)


def box_lattice(counts: tuple[int, int, int], spacing: float) -> tuple[np.ndarray, tuple, tuple]:
    """Masses on a ``counts`` grid ``spacing`` apart, edge springs between grid neighbours and
    cross springs on every square's two diagonals: each cell a cube braced on all six faces, as
    Mr. Jello (paper, Figure 5) is for counts (2, 2, 2). Writes lattices for character files."""
    nodes = np.array(list(itertools.product(*(range(n) for n in counts))), float) * spacing
    grid = np.rint(nodes / spacing).astype(int)
    springs, kinds = [], []
    for i, j in itertools.combinations(range(len(nodes)), 2):
        step = np.abs(grid[i] - grid[j])
        if step.max() == 1 and step.sum() in (1, 2):  # 1: an edge, 2: a face diagonal, 3: a body diagonal (none)
            springs.append((i, j))
            kinds.append("edge" if step.sum() == 1 else "cross")
    return nodes, tuple(springs), tuple(kinds)
