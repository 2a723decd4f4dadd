"""The data that defines an articulated character: rods, two-angle joints, contact points.

Every coordinate is in the rest pose, in the world frame (x forward, y left, z up), with the
contact spheres of the feet touching the ground. Each rod but the root hangs from its parent by
a joint with two Euler angles, theta and psi, rotations about two world-aligned axes of the rest
pose ("x", "y" or "z"). Angles are zero in the rest pose.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Rod:
    """One rigid rod (a solid cylinder for its inertia) and the joint that holds it to its parent."""

    name: str
    parent: str | None  # None for the root rod
    start: tuple[float, float, float]  # m; the joint with the parent (for the root: one end)
    end: tuple[float, float, float]  # m
    mass: float  # kg
    radius: float = 0.03  # m
    axes: tuple[str, str] = ("y", "x")  # theta, psi rotation axes
    theta_limits: tuple[float, float] = (-0.8, 0.8)  # rad; the range of target angles
    psi_limits: tuple[float, float] = (-0.3, 0.3)
    max_torque: float = 20.0  # N m on each of the joint's two axes
    contacts: tuple[float, ...] = ()  # contact spheres at these fractions along start -> end
    feet: tuple[float, ...] = ()  # which of those contacts are feet (they count footfalls)

    def __post_init__(self) -> None:
        if not set(self.feet) <= set(self.contacts):
            raise ValueError(f"rod {self.name!r}: feet {list(self.feet)} must be among its contacts {list(self.contacts)}")
        if len(self.axes) != 2 or not set(self.axes) <= {"x", "y", "z"} or self.axes[0] == self.axes[1]:
            raise ValueError(f"rod {self.name!r}: axes must be two different of 'x', 'y', 'z', got {list(self.axes)}")
        if self.mass <= 0 or self.radius <= 0 or self.length <= 0 or self.max_torque <= 0:
            raise ValueError(f"rod {self.name!r}: mass, radius, length and max_torque must be positive")
        for label, (low, high) in (("theta_limits", self.theta_limits), ("psi_limits", self.psi_limits)):
            if not low <= 0.0 <= high:
                raise ValueError(f"rod {self.name!r}: {label} must hold the rest angle 0, got {[low, high]}")

    @property
    def vector(self) -> np.ndarray:
        return np.subtract(self.end, self.start, dtype=float)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.vector))


@dataclass(frozen=True)
class ArticulatedSpec:
    """A character: its rods (``rods[0]`` is the root) and the settings of its joints.

    Joints are driven by PD torques toward commanded angles, clipped to ``max_torque``:
    ``kp = max_torque / saturation`` (the limit is reached at ``saturation`` rad of error) and
    ``kd = kp * damping_time``. Both are capped for the stability of explicit PD at the time step
    dt: with I the rest-pose inertia of what the joint moves (its subtree) about its axis,
    ``kp <= 0.1 I / dt^2`` and ``kd <= 0.08 I / dt``. The joint's effective inertia can be far
    below I (a free shin swinging on a free thigh), so larger explicit damping made the shins
    chatter and walk the standing figures away; smaller caps were tested and keep Rex and Cujo
    still in the rest pose (tests/test_articulated.py). Gains from the subtree inertia alone
    were too weak to carry the body.
    A fall is the root's up axis tilting more than 60 degrees from vertical or the root dropping
    below ``fall_height`` times its rest height.

    Every motion from the rest pose starts with the whole figure moving at ``start_velocity``
    (m/s, world frame): zero for the quadrupeds; a push for a figure that could otherwise stand
    forever in perfect, unphysical balance on point feet.
    """

    name: str
    rods: tuple[Rod, ...]
    contact_radius: float = 0.02
    friction: float = 0.8
    saturation: float = 0.25  # rad
    damping_time: float = 0.05  # s
    fall_height: float = 0.5
    fall_tilt_cos: float = 0.5
    start_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s
    description: str = ""

    def __post_init__(self) -> None:
        if len(self.rods) < 2:
            raise ValueError(f"{self.name}: a figure needs a root rod and at least one jointed rod, got {len(self.rods)}")
        names = [r.name for r in self.rods]
        if len(set(names)) != len(names) or self.rods[0].parent is not None:
            raise ValueError(f"{self.name}: rod names must be unique and rods[0] the root")
        for i, rod in enumerate(self.rods[1:], 1):
            if rod.parent not in names[:i]:
                raise ValueError(f"{self.name}: rod {rod.name!r} must come after its parent {rod.parent!r}")

    @property
    def n_rods(self) -> int:
        return len(self.rods)

    @property
    def n_angles(self) -> int:
        return 2 * (self.n_rods - 1)

    @property
    def angle_limits(self) -> np.ndarray:
        """(n_angles, 2): theta and psi limits of each joint in turn."""
        return np.array([lim for r in self.rods[1:] for lim in (r.theta_limits, r.psi_limits)], float)

    @property
    def angle_names(self) -> list[str]:
        return [f"{r.name}.{a}" for r in self.rods[1:] for a in ("theta", "psi")]

    @property
    def contact_points(self) -> list[tuple[str, float]]:
        return [(r.name, f) for r in self.rods for f in r.contacts]

    @property
    def foot_indices(self) -> list[int]:
        """Indices (in :attr:`contact_points`) of the feet: the contacts each rod lists in ``feet``."""
        feet = {(r.name, f) for r in self.rods for f in r.feet}
        return [k for k, point in enumerate(self.contact_points) if point in feet]

    @property
    def total_mass(self) -> float:
        return float(sum(r.mass for r in self.rods))

    def mirror_angles(self) -> tuple[np.ndarray, np.ndarray]:
        """The left-right mirror of a posture: ``mirrored = sign * angles[index]``.

        The mirror is the figure's x-z plane (y -> -y): a rod named ``left...`` trades places with
        its ``right...`` twin (``front_left_thigh`` with ``front_right_thigh``), others with
        themselves; a rotation about y (pitch) keeps its sign, one about x or z (roll, yaw) flips
        it. A ValueError if the figure is not mirror-symmetric (a twin missing, or limits that
        do not mirror onto each other).
        """
        names = [r.name for r in self.rods[1:]]
        index, sign = [], []
        for rod in self.rods[1:]:
            twin = rod.name.replace("left", "\0").replace("right", "left").replace("\0", "right")
            if twin not in names:
                raise ValueError(f"{self.name}: rod {rod.name!r} has no mirror twin {twin!r}")
            other = self.rods[1 + names.index(twin)]
            for k, (axis, limits) in enumerate(zip(rod.axes, (rod.theta_limits, rod.psi_limits))):
                flip = -1.0 if axis in ("x", "z") else 1.0
                twin_limits = (other.theta_limits, other.psi_limits)[k]
                mirrored = tuple(sorted(flip * np.array(twin_limits)))
                if other.axes[k] != axis or not np.allclose(mirrored, limits):
                    raise ValueError(f"{self.name}: {rod.name}'s angle {k} does not mirror onto {twin}'s")
                index.append(2 * names.index(twin) + k)
                sign.append(flip)
        return np.array(index), np.array(sign)
