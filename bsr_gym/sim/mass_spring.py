"""A mass-spring lattice on PyBullet: spheres for the masses, spring forces from numpy.

PyBullet integrates gravity, ground contact and Coulomb friction; the springs are ours. Each
step reads the 8 positions (one call per mass), derives velocities by finite differences,
computes all spring forces with two small matrix products through a fixed incidence matrix,
and applies one force per mass. Finite differences are exact here, not an approximation:
PyBullet's semi-implicit Euler sets x[k+1] = x[k] + v[k+1] dt, so (x[k+1] - x[k]) / dt is the
velocity it stores (measured equal to getBaseVelocity within 3e-14 m/s); dropping those calls
saves a third of the per-step Python time.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from bsr_gym.characters.mass_spring import MassSpringSpec
from bsr_gym.sim.world import World

# A point mass of a 0.5 m jelly moving faster than this has left physics behind.
DIVERGENCE_SPEED = 50.0  # m/s
_DIVERGENCE_CHECK_EVERY = 8  # steps; cheap enough, and early enough to stop before inf


@dataclass
class MassSpringTrajectory:
    """What one simulated motion leaves behind, for tasks to score."""

    positions: np.ndarray  # (steps_run + 1, n_masses, 3), index 0 is the start
    masses: np.ndarray  # (n_masses,)
    time_step: float
    diverged: bool

    @property
    def com(self) -> np.ndarray:
        return np.einsum("npi,p->ni", self.positions, self.masses) / self.masses.sum()


class MassSpringBody:
    """Builds a :class:`MassSpringSpec` in a :class:`World` and simulates it under commands."""

    def __init__(self, world: World, spec: MassSpringSpec) -> None:
        self.world, self.spec = world, spec
        client = world.client
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=spec.radius, physicsClientId=client)
        self.start = spec.nodes + np.array([0.0, 0.0, spec.radius])
        self.ids = [
            p.createMultiBody(spec.mass, shape, basePosition=tuple(x), physicsClientId=client)
            for x in self.start
        ]
        for body in self.ids:
            # A point mass has no rotational freedom: a huge inertia keeps the spheres from
            # rolling, so ground friction acts as sliding Coulomb friction on a point.
            p.changeDynamics(
                body, -1, lateralFriction=spec.friction, localInertiaDiagonal=(1e6,) * 3,
                linearDamping=0.0, angularDamping=0.0, restitution=0.0, physicsClientId=client,
            )
        a, b = np.array(spec.springs).T
        incidence = np.zeros((spec.n_springs, len(self.ids)))  # spring s pulls mass a[s] toward b[s]
        incidence[np.arange(spec.n_springs), a] = -1.0
        incidence[np.arange(spec.n_springs), b] = 1.0
        self.incidence = incidence
        self.stiffness = spec.per_spring(spec.edge_stiffness, spec.cross_stiffness)
        self.damping = spec.per_spring(spec.edge_damping, spec.cross_damping)
        self.masses = np.full(len(self.ids), spec.mass)

    def reset(self) -> None:
        """Put every mass back at its start, at rest (bit-identical to a fresh build; tested)."""
        client = self.world.client
        for body, x in zip(self.ids, self.start):
            p.resetBasePositionAndOrientation(body, tuple(x), (0.0, 0.0, 0.0, 1.0), physicsClientId=client)
            p.resetBaseVelocity(body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=client)

    def simulate(self, rest_lengths: np.ndarray, timed: bool = False) -> MassSpringTrajectory:
        """Run one motion from the start state; ``rest_lengths[k]`` holds during step k."""
        self.reset()
        n_steps = len(rest_lengths)
        client, ids = self.world.client, self.ids
        get_position, apply_force, world_frame = p.getBasePositionAndOrientation, p.applyExternalForce, p.WORLD_FRAME
        step = self.world.stepper(timed)
        inv_dt = 1.0 / self.world.config.time_step
        B, Bt = self.incidence, np.ascontiguousarray(-self.incidence.T)
        k, c_per_dt = self.stiffness, self.damping * inv_dt
        positions = np.empty((n_steps + 1, len(ids), 3))
        positions[0] = previous = self.start
        d_previous = B @ previous
        diverged = False
        for i in range(n_steps):
            x = positions[i]
            if i % _DIVERGENCE_CHECK_EVERY == 0 and not np.abs(x - previous).max() * inv_dt < DIVERGENCE_SPEED:
                diverged = True  # also catches NaN, for which every comparison is False
                break
            # Spring s joins masses a -> b along d = x_b - x_a; its tension (positive when
            # stretched) is k (|d| - rest) + c (relative velocity along d), and the relative
            # velocity is the change of d over the step (see the module docstring).
            d = B @ x
            length = np.sqrt((d * d).sum(axis=1))
            tension_per_length = (k * (length - rest_lengths[i]) + c_per_dt * ((d - d_previous) * d).sum(axis=1) / length) / length
            for body, force, at in zip(ids, (Bt @ (tension_per_length[:, None] * d)).tolist(), x.tolist()):
                apply_force(body, -1, force, at, world_frame, physicsClientId=client)
            step()
            previous, d_previous = x, d
            positions[i + 1] = [get_position(body, physicsClientId=client)[0] for body in ids]
        else:
            i = n_steps
        return MassSpringTrajectory(positions[: i + 1], self.masses, self.world.config.time_step, diverged)


class MassSpringPainter:
    """Draws a mass-spring body for the renderer.

    Each spring is drawn as two visual-only capsules of half its natural length, one from each
    end toward the other: they leave a gap when the spring is stretched and overlap when it is
    compressed. Created only when frames are asked for; the capsules have no mass and no
    collision shape, so they never touch the physics.
    """

    COLORS = {"edge": (0.85, 0.1, 0.2, 1.0), "cross": (0.95, 0.55, 0.6, 1.0)}

    def __init__(self, world: World, body: MassSpringBody) -> None:
        from bsr_gym.render import Camera, capsule_between

        self.world, self.body = world, body
        spec = body.spec
        self.ends = np.array(spec.springs)
        self.half = spec.natural_lengths / 2
        self.capsules = [[capsule_between(world.client, 0.01, half, self.COLORS[kind]) for _ in range(2)]
                         for kind, half in zip(spec.spring_kinds, self.half)]
        self.camera = Camera(world.client, distance=4.0 * spec.side)

    def frame(self, positions: np.ndarray) -> np.ndarray:
        from bsr_gym.render import orientation_along

        c = self.world.client
        for body, x in zip(self.body.ids, positions):
            p.resetBasePositionAndOrientation(body, tuple(x), (0, 0, 0, 1), physicsClientId=c)
        for pair, (a, b), half in zip(self.capsules, self.ends, self.half):
            along = positions[b] - positions[a]
            unit = along / np.linalg.norm(along)
            turn = orientation_along(along)
            for capsule, origin, sign in zip(pair, (positions[a], positions[b]), (1.0, -1.0)):
                p.resetBasePositionAndOrientation(capsule, tuple(origin + sign * unit * half / 2), turn, physicsClientId=c)
        frame = self.camera.frame(positions.mean(axis=0))
        self.body.reset()
        return frame
