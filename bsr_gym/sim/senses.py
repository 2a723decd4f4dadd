"""The physical senses of an articulated figure (paper §2.2, footnote 4), filtered and normalized.

In order: the height of the centre of mass; the linear velocity, angular velocity and up vector
of the root rod, each 3D in the root's own frame; the normal contact force and the collision
impulse at every possible contact point; the Euler angles of every joint. For Bob the Biped that
is 1 + 3 + 3 + 3 + 2 + 2 + 20 = 34 senses.

- Contact force: the sum of the engine's normal forces at the contact sphere (N), as solved in
  the previous step; the first step of a motion reads none (before any step PyBullet still
  reports the contacts where the previous motion ended, which would leak between evaluations).
  :class:`Senses` is the engine-free part; :class:`PybulletSenses` reads PyBullet, and
  :class:`bsr_gym.sim.mujoco_body.MujocoSenses` MuJoCo.
- Collision impulse: the rise of that force since the last reading times the reading period
  (N s), zero while the force holds or falls, so it marks impacts.
- Every sense passes a first-order low-pass filter with time constant ``FILTER_TAU`` (cutoff
  about 3 Hz) and is mapped linearly onto [-1, 1] from the documented range below, then clipped.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from bsr_gym.compiled import njit
from bsr_gym.engines import pybullet as p
from bsr_gym.sim.kabsch_numba import read_mass_spring_senses
from bsr_gym.sim.mass_spring import body_rotations

FILTER_TAU = 0.05  # s


@njit(cache=True)
def _filter(raw, n, q, last_force, dt, center, scale, filtered, keep, first):
    """Impulses from the force rise, the angles in, then normalize and low-pass ``raw`` into
    ``filtered`` (in place); returns the clipped senses. The operations of numpy's elementwise
    version in the same order (so the same floats), in one compiled pass: numpy's dozen calls on
    arrays of 34 were a third of a sensor motion's time outside the engine."""
    for k in range(n):
        rise = raw[10 + k] - last_force[k]
        raw[10 + n + k] = (rise if rise > 0.0 else 0.0) * dt
        last_force[k] = raw[10 + k]
    raw[10 + 2 * n:] = q
    out = np.empty(raw.shape[0])
    for k in range(raw.shape[0]):
        normalized = (raw[k] - center[k]) * scale[k]
        value = normalized if first else normalized + (filtered[k] - normalized) * keep
        filtered[k] = value
        out[k] = value if not (value < -1.0 or value > 1.0) else (-1.0 if value < -1.0 else 1.0)
    return out


def sense_count(spec) -> int:
    """Number of senses of a character: 10 + 2 per contact point + 1 per joint angle."""
    return 10 + 2 * len(spec.contact_points) + spec.n_angles


class Senses(ABC):
    """Reads, filters and normalizes the senses of one figure each step; what an engine reports
    (the state, the contact forces) is read by its subclass's :meth:`_measure`."""

    def __init__(self, body) -> None:
        spec, world = body.spec, body.world
        self.body = body
        self.set_period(world.config.time_step)  # the controller sets its own reading period
        self.rest_height = float(body.rest_com_height)
        weight = spec.total_mass * world.config.gravity
        contacts = spec.contact_points
        self.n_contacts = len(contacts)
        self.names = (["com_height"] + [f"velocity.{a}" for a in "xyz"] + [f"angular_velocity.{a}" for a in "xyz"]
                      + [f"up.{a}" for a in "xyz"] + [f"contact_force.{r}@{f:g}" for r, f in contacts]
                      + [f"impulse.{r}@{f:g}" for r, f in contacts] + [f"angle.{n}" for n in spec.angle_names])
        low = np.concatenate([[0.0], [-3.0] * 3, [-10.0] * 3, [-1.0] * 3, [0.0] * self.n_contacts,
                              [0.0] * self.n_contacts, spec.angle_limits[:, 0]])
        high = np.concatenate([[1.5 * self.rest_height], [3.0] * 3, [10.0] * 3, [1.0] * 3, [weight] * self.n_contacts,
                               [0.05 * weight] * self.n_contacts, spec.angle_limits[:, 1]])
        self.low, self.high = low, high
        self.center, self.scale = (low + high) / 2, 2.0 / (high - low)
        self.size = sense_count(spec)
        self._raw = np.empty(self.size)
        self.reset()

    def reset(self) -> None:
        self.filtered = None
        self.last_force = np.zeros(self.n_contacts)

    def set_period(self, period: float) -> None:
        """How often :meth:`read` is called (s): the filter and the impulse use it."""
        self.dt, self.keep = period, math.exp(-period / FILTER_TAU)

    @abstractmethod
    def _measure(self, raw: np.ndarray, first: bool) -> None:
        """Fill ``raw[:10 + n_contacts]``: the centre of mass's height, the root's velocity, angular
        velocity and up vector in its own frame, each contact sphere's normal force (none on the
        ``first`` reading of a motion)."""

    def read(self, q: np.ndarray) -> np.ndarray:
        """The filtered, normalized senses now (``q``: the joint angles just read)."""
        first = self.filtered is None
        if first:
            self.filtered = np.empty(self.size)
        self._measure(self._raw, first)
        # normalizing is affine, so filtering before or after it is the same
        return _filter(self._raw, self.n_contacts, np.asarray(q, float), self.last_force, self.dt, self.center,
                       self.scale, self.filtered, self.keep, first)


class PybulletSenses(Senses):
    """The senses of a PyBullet figure (:class:`ArticulatedBody` or :class:`UrdfBody`).

    This runs at the controller's rate inside the simulation loop, so it makes five PyBullet
    calls and a dozen numpy operations on preallocated arrays, and the centre-of-mass height
    is summed in plain Python over the links' z coordinates.
    """

    def __init__(self, body) -> None:
        super().__init__(body)
        world = body.world
        self.client, self.ground = world.client, world.ground
        self.on_bumps = not world.terrain.flat
        # link index -> (contact indices, their offsets in the link frame) to tell spheres apart
        self._contact_of: dict[int, list[tuple[int, np.ndarray]]] = {}
        for k, (link, offset) in enumerate(body.contacts):
            self._contact_of.setdefault(link, []).append((k, offset))
        self._rod_links = body.rod_links
        self._root_mass, self._link_masses = float(body.masses[0]), [float(m) for m in body.masses[1:]]
        self._mass = float(body.masses.sum())

    def _measure(self, raw: np.ndarray, first: bool) -> None:
        c, body = self.client, self.body.id
        position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=c)
        linear, angular = p.getBaseVelocity(body, physicsClientId=c)
        rotation = np.reshape(p.getMatrixFromQuaternion(orientation), (3, 3))
        links = p.getLinkStates(body, self._rod_links, physicsClientId=c)
        n = self.n_contacts
        raw[0] = (self._root_mass * position[2] + sum(m * s[0][2] for m, s in zip(self._link_masses, links))) / self._mass
        raw[1:7] = (np.array((linear, angular)) @ rotation).ravel()  # both velocities in the root's frame
        raw[7:10] = rotation[2]  # the world's up axis in the root's frame
        force = raw[10 : 10 + n]
        force[:] = 0.0
        if first:
            contacts = ()
        elif self.on_bumps:  # the plane and the bumps' blocks: every contact of the figure (it has no others)
            contacts = p.getContactPoints(bodyA=body, physicsClientId=c)
        else:
            contacts = p.getContactPoints(bodyA=body, bodyB=self.ground, physicsClientId=c)
        for contact in contacts:
            if contact[1] != body:  # reported the other way round: the figure's side is B
                contact = (*contact[:3], contact[4], contact[3], contact[6], contact[5], *contact[7:])
            spheres = self._contact_of.get(contact[3], ())
            if len(spheres) == 1:
                force[spheres[0][0]] += contact[9]
            elif spheres:  # several spheres on one rod: the nearest to the contact point
                local = rotation.T @ (np.array(contact[5]) - self._link_origin(contact[3], position))
                force[min(spheres, key=lambda sphere: float(np.sum((sphere[1] - local) ** 2)))[0]] += contact[9]

    def _link_origin(self, link: int, position) -> np.ndarray:
        return np.asarray(position if link == -1 else self.body.link_frame(link)[0])


class MassSpringSenses:
    """What Mr. Jello's per-step twin observes, normalized to [-1, 1] like the figures' senses.

    In order: the centre of mass's height (0 to 2 side lengths) and velocity (3, +-3 m/s), the
    body's up axis (3, from the Kabsch fit of its rest shape), every mass's position relative to
    the centre of mass (24, +-1 side length), every mass's velocity (24, +-3 m/s) and whether it
    touches the ground (8, +1 within 2 mm of it, else -1): 63 senses. Velocities are finite
    differences of the positions, exact for PyBullet's integrator (see :mod:`bsr_gym.sim.mass_spring`).
    They are the state itself, so unlike the figures' senses they are not low-pass filtered.
    """

    @staticmethod
    def count(spec) -> int:
        """Number of senses of a lattice: 7 + 7 per mass."""
        return 7 + 7 * len(spec.nodes)

    def __init__(self, body) -> None:
        spec = body.spec
        self.reference, self.radius, self.side = spec.nodes, spec.radius, spec.side
        self.weights = body.masses / body.masses.sum()
        self.inv_dt = 1.0 / body.time_step
        n = len(body.start)
        self.size = self.count(spec)
        self.names = (["com_height"] + [f"com_velocity.{a}" for a in "xyz"] + [f"up.{a}" for a in "xyz"]
                      + [f"position.{m}.{a}" for m in range(n) for a in "xyz"]
                      + [f"velocity.{m}.{a}" for m in range(n) for a in "xyz"] + [f"contact.{m}" for m in range(n)])
        self.scale = np.concatenate([[1.0 / self.side], [1 / 3.0] * 3, [1.0] * 3, [1.0 / self.side] * 3 * n,
                                     [1 / 3.0] * 3 * n, [1.0] * n])
        self._rest = np.ascontiguousarray(self.reference - self.reference.mean(axis=0), dtype=float)
        self._rotation = np.empty((1, 3, 3))

    def read(self, positions: np.ndarray, previous: np.ndarray) -> np.ndarray:
        """The senses at ``positions`` (n, 3), one physics step after ``previous`` (compiled: the
        twin reads them every control step; the numpy form is :meth:`read_reference`)."""
        out = np.empty(self.size)
        read_mass_spring_senses(np.ascontiguousarray(positions, dtype=float), np.ascontiguousarray(previous, dtype=float),
                                self._rest, self.weights, self.inv_dt, self.radius, self.side, self.scale,
                                self._rotation, out)
        return out

    def read_reference(self, positions: np.ndarray, previous: np.ndarray) -> np.ndarray:
        """:meth:`read` in numpy (SVD Kabsch fit): equal to it to about 1e-12."""
        com = self.weights @ positions
        velocity = (positions - previous) * self.inv_dt
        up = body_rotations(positions[None], self.reference)[0][:, 2]
        touching = np.where(positions[:, 2] - self.radius < 0.002, 1.0, -1.0)
        raw = np.concatenate([[com[2] - self.side], self.weights @ velocity, up, (positions - com).ravel(),
                              velocity.ravel(), touching])
        return np.clip(np.nan_to_num(raw * self.scale), -1.0, 1.0)
