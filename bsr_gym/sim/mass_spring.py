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

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.spatial.transform import Rotation

from bsr_gym.engines import pybullet as p
from bsr_gym.characters.mass_spring import MassSpringSpec
from bsr_gym.sim.world import World

# A point mass of a 0.5 m jelly moving faster than this has left physics behind.
DIVERGENCE_SPEED = 50.0  # m/s
DIVERGENCE_CHECK_EVERY = 8  # steps; cheap enough, and early enough to stop before inf


def body_rotations(positions: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations best mapping ``reference`` (P, 3) onto each ``positions[k]`` (batched Kabsch)."""
    moved = positions - positions.mean(axis=1, keepdims=True)
    rest = reference - reference.mean(axis=0)
    u, _, vt = np.linalg.svd(np.einsum("pi,npj->nij", rest, moved))
    flip = np.sign(np.linalg.det(np.einsum("nij,njk->nik", u, vt)))  # no reflections
    u[:, :, -1] *= flip[:, None]
    return np.einsum("nij,njk->nki", u, vt)


def rotation_steps(rotations: np.ndarray) -> np.ndarray:
    """(n - 1, 3) rotation vectors of the turn from each of ``rotations`` (n, 3, 3) to the next."""
    return Rotation.from_matrix(np.einsum("nij,nkj->nik", rotations[1:], rotations[:-1])).as_rotvec()


class Kinematics:
    """How a trajectory's body rotations are fitted: numpy's SVD and scipy (the reference).
    The numba engine's trajectories carry a compiled equivalent (same results to about 1e-15)."""

    rotations = staticmethod(body_rotations)
    rotation_steps = staticmethod(rotation_steps)


@dataclass
class MassSpringTrajectory:
    """What one simulated motion leaves behind, for tasks to score."""

    positions: np.ndarray  # (steps_run + 1, n_masses, 3), index 0 is the start
    masses: np.ndarray  # (n_masses,)
    time_step: float
    diverged: bool
    fitted: dict = field(default_factory=dict)  # reference id -> rotations of a prefix (shared by views of one motion)
    kinematics: type = Kinematics

    def rotations(self, reference: np.ndarray) -> np.ndarray:
        """(n, 3, 3) :func:`body_rotations` of every frame."""
        return self._per_frame("rotations", reference, len(self.positions),
                               lambda start: self.kinematics.rotations(self.positions[start:], reference))

    def rotation_steps(self, reference: np.ndarray) -> np.ndarray:
        """(n - 1, 3) rotation vectors of the body's turn from each frame to the next."""
        rotations = self.rotations(reference)
        return self._per_frame("steps", reference, len(rotations) - 1,
                               lambda start: self.kinematics.rotation_steps(rotations[start:]))

    def _per_frame(self, name: str, reference: np.ndarray, n: int, compute) -> np.ndarray:
        """Rows 0..n-1 of a per-frame quantity; ``compute(start)`` gives rows start..n-1.

        A per-step env scores a growing view of one motion every step; the views share
        ``fitted``, so rows computed for an earlier view are kept, not computed again.
        """
        key = (name, id(reference))
        done = self.fitted[key][1] if key in self.fitted else None
        if done is None or len(done) < n:
            # the whole array when nothing is cached, not a concatenation: the memory layout
            # decides the rounding of later einsums, and one-step fitnesses stay what they were
            done = compute(0) if done is None else np.concatenate([done, compute(len(done))])
            self.fitted[key] = (reference, done)  # keeps reference alive, so its id stays its own
        return done[:n]

    @cached_property
    def com(self) -> np.ndarray:
        """(n, 3) centre of mass of every frame (computed once: tasks and the info both ask)."""
        return np.einsum("npi,p->ni", self.positions, self.masses) / self.masses.sum()


class MassSpringBody:
    """Builds a :class:`MassSpringSpec` in a :class:`World` and simulates it under commands."""

    def __init__(self, world: World, spec: MassSpringSpec) -> None:
        self.world, self.spec = world, spec
        client = world.client
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=spec.radius, physicsClientId=client)
        self.start = spec.start_positions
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
        self.stiffness, self.damping = spec.stiffness, spec.damping
        self.masses = np.full(len(self.ids), spec.mass)

    def reset(self) -> None:
        """Put every mass back at its start, at rest (bit-identical to a fresh build; tested)."""
        client = self.world.client
        for body, x in zip(self.ids, self.start):
            p.resetBasePositionAndOrientation(body, tuple(x), (0.0, 0.0, 0.0, 1.0), physicsClientId=client)
            p.resetBaseVelocity(body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=client)

    @property
    def time_step(self) -> float:
        return self.world.config.time_step

    def motion(self, n_steps: int, timed: bool = False) -> "MassSpringMotion":
        """A motion from the start state, to advance a step at a time."""
        return MassSpringMotion(self, n_steps, timed)

    def simulate_batch(self, rest_lengths: np.ndarray) -> list[MassSpringTrajectory]:
        """:meth:`simulate` for each candidate of ``rest_lengths`` (C, n_steps, n_springs), in turn."""
        return [self.simulate(commands) for commands in rest_lengths]

    def play_batch(self, genome, vectors: np.ndarray, n_steps: int, timed: bool = False) -> list[MassSpringTrajectory]:
        """Motions of the time-based controllers ``vectors`` (C, D) of ``genome``
        (:class:`bsr_gym.controllers.mass_spring_bsr.MassSpringGenome`), in turn."""
        spec, dt = self.spec, self.time_step
        return [self.simulate(genome.decode(x).rest_length_commands(n_steps, dt, spec.natural_lengths,
                                                                    spec.actuation_tau), timed) for x in vectors]

    def simulate(self, rest_lengths: np.ndarray, timed: bool = False) -> MassSpringTrajectory:
        """Run one motion from the start state; ``rest_lengths[k]`` holds during step k."""
        motion = MassSpringMotion(self, len(rest_lengths), timed)
        advance = motion.advance
        for lengths in rest_lengths:
            if advance(lengths):
                break
        return motion.trajectory()


class MassSpringMotion:
    """One motion of a :class:`MassSpringBody` from its start state, a physics step at a time.

    Both the one-step envs (:meth:`MassSpringBody.simulate`) and the per-step twins drive this
    object, so a motion is the same, bit for bit, whichever env runs it.
    """

    def __init__(self, body: MassSpringBody, n_steps: int, timed: bool = False) -> None:
        body.reset()
        self.body, self.n_steps = body, n_steps
        self._step = body.world.stepper(timed)
        self.inv_dt = 1.0 / body.world.config.time_step
        self.Bt = np.ascontiguousarray(-body.incidence.T)
        self.c_per_dt = body.damping * self.inv_dt
        self.positions = np.empty((n_steps + 1, len(body.ids), 3))
        self.positions[0] = self.previous = body.start
        self.d_previous = body.incidence @ body.start
        self.steps = 0  # physics steps done
        self.diverged = self.ended = False
        self.fell = False  # a cube has no fall (the per-step twins ask every motion)
        self._fitted: dict = {}  # body rotations of the frames so far, for every trajectory() view
        self.kinematics = Kinematics  # how its trajectories fit body rotations (a twin, scoring every step, compiles them)

    def advance(self, rest_lengths: np.ndarray) -> bool:
        """One physics step with these spring rest lengths; True when the motion has ended (the
        step count reached, or a divergence found before the step, which is then not taken)."""
        body, i = self.body, self.steps
        client, inv_dt = body.world.client, self.inv_dt
        x = self.positions[i]
        if i % DIVERGENCE_CHECK_EVERY == 0 and not np.abs(x - self.previous).max() * inv_dt < DIVERGENCE_SPEED:
            self.diverged = self.ended = True  # also catches NaN, for which every comparison is False
            return True
        # Spring s joins masses a -> b along d = x_b - x_a; its tension (positive when
        # stretched) is k (|d| - rest) + c (relative velocity along d), and the relative
        # velocity is the change of d over the step (see the module docstring).
        d = body.incidence @ x
        length = np.sqrt((d * d).sum(axis=1))
        tension_per_length = (body.stiffness * (length - rest_lengths)
                              + self.c_per_dt * ((d - self.d_previous) * d).sum(axis=1) / length) / length
        apply_force, world_frame = p.applyExternalForce, p.WORLD_FRAME
        for mass, force, at in zip(body.ids, (self.Bt @ (tension_per_length[:, None] * d)).tolist(), x.tolist()):
            apply_force(mass, -1, force, at, world_frame, physicsClientId=client)
        self._step()
        self.previous, self.d_previous = x, d
        get_position = p.getBasePositionAndOrientation
        self.positions[i + 1] = [get_position(mass, physicsClientId=client)[0] for mass in body.ids]
        self.steps = i + 1
        self.ended = self.steps == self.n_steps
        return self.ended

    def trajectory(self) -> MassSpringTrajectory:
        """The positions so far (a view: the motion keeps writing into it)."""
        body = self.body
        return MassSpringTrajectory(self.positions[: self.steps + 1], body.masses, body.world.config.time_step,
                                    self.diverged, self._fitted, self.kinematics)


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
        self.camera = Camera(world.client, distance=4.0 * spec.extent, ground=None if world.gui else world.ground)

    def frame(self, positions: np.ndarray, live: bool = False) -> np.ndarray:
        """A frame of the body at ``positions``. ``live=True``: the body is there now, mid-motion
        (a per-step env), so draw it without moving or resetting anything."""
        from bsr_gym.sim.rods import orientation_along

        c = self.world.client
        if not live:
            for body, x in zip(self.body.ids, positions):
                p.resetBasePositionAndOrientation(body, tuple(x), (0, 0, 0, 1), physicsClientId=c)
        for pair, (a, b), half in zip(self.capsules, self.ends, self.half):
            along = positions[b] - positions[a]
            unit = along / np.linalg.norm(along)
            turn = orientation_along(along)
            for capsule, origin, sign in zip(pair, (positions[a], positions[b]), (1.0, -1.0)):
                p.resetBasePositionAndOrientation(capsule, tuple(origin + sign * unit * half / 2), turn, physicsClientId=c)
        # the camera follows him along the ground, not up and down, so a jump shows the air under him
        centre = positions.mean(axis=0)
        frame = self.camera.frame((centre[0], centre[1], self.body.spec.side / 2))
        if not live:
            self.body.reset()
        return frame
