"""A mass-spring lattice simulated in compiled loops (numba), many controllers at once.

The second engine of the mass-spring envs (``backend="numba"``), beside PyBullet, which stays the
default and the reference. A lattice of point masses needs nothing of a rigid-body engine but a
ground contact, so the whole motion runs in one compiled loop: no Python per step, no call per
mass. It reproduces what PyBullet does to these bodies, measured on PyBullet 3.2.7
(docs/backends.md has the probes and the agreement):

- semi-implicit Euler: ``v += dt F / m`` (springs and gravity), then contacts, then ``x += dt v``;
- a contact exists while a mass's height above the ground, less its radius, is below
  ``CONTACT_THRESHOLD``; the ground pushes the normal velocity up to ``-d / dt`` (``d`` > 0: it
  arrives on the ground, not through it) or ``-ERP d / dt`` (``d`` <= 0: it recovers a fraction of
  the penetration per step), with ``d`` the height less the radius plus ``CONTACT_SLOP``;
- Coulomb friction as one impulse against the tangential velocity, at most ``mu`` times the
  normal impulse (PyBullet solves its two friction directions, the first along that velocity,
  so a point mass sees the same). Each mass has one contact, so the solve is exact in one pass
  where PyBullet iterates.

Every candidate of a batch runs through the same scalar loop, with no reordering of floating
point (no fastmath, no threads; numpy's error model, so a division by zero gives inf or NaN, which
the divergence check turns into the diverged penalty, instead of raising): a controller's motion
is bit for bit the same whatever batch it is in and however the batch is split among workers. Masses do not collide with each other (in
PyBullet neither do they, at the lattice's spacing).
"""
from __future__ import annotations

import math

import numpy as np

from bsr_gym.characters.mass_spring import MassSpringSpec
from bsr_gym.compiled import njit
from bsr_gym.controllers.schedule import powers
from bsr_gym.sim.kabsch_numba import CompiledKinematics
from bsr_gym.sim.mass_spring import DIVERGENCE_CHECK_EVERY, DIVERGENCE_SPEED, MassSpringTrajectory
from bsr_gym.sim.world import PhysicsConfig

# PyBullet's sphere-on-plane contact, measured (benchmarks/probe_pybullet_contact.py)
CONTACT_ERP = 0.08  # fraction of a penetration removed per step
CONTACT_SLOP = 1e-5  # m: the contact aims this far below the surface
CONTACT_THRESHOLD = 4e-4 * np.sqrt(3.0)  # m above the surface at which a contact begins

@njit(cache=True, error_model="numpy")
def _too_fast(v, limit):
    """True when a velocity component of ``v`` (P, 3) reaches ``limit`` or is NaN."""
    for m in range(v.shape[0]):
        for j in range(3):
            if not abs(v[m, j]) < limit:
                return True
    return False


@njit(cache=True, error_model="numpy")
def _physics_step(x, v, rest, springs, stiffness, damping, inv_mass, gravity, friction, dt, radius, force, out):
    """One step of one motion: ``x``, ``v`` (P, 3) in place, ``rest`` (S,) rest lengths, positions into ``out``."""
    for m in range(x.shape[0]):
        force[m, 0] = 0.0
        force[m, 1] = 0.0
        force[m, 2] = -gravity / inv_mass[m]
    for s in range(springs.shape[0]):
        a, b = springs[s, 0], springs[s, 1]
        d0 = x[b, 0] - x[a, 0]
        d1 = x[b, 1] - x[a, 1]
        d2 = x[b, 2] - x[a, 2]
        length = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        closing = ((v[b, 0] - v[a, 0]) * d0 + (v[b, 1] - v[a, 1]) * d1 + (v[b, 2] - v[a, 2]) * d2) / length
        # tension (positive when stretched) per metre of d, pulling a toward b
        per_length = (stiffness[s] * (length - rest[s]) + damping[s] * closing) / length
        force[a, 0] += per_length * d0
        force[a, 1] += per_length * d1
        force[a, 2] += per_length * d2
        force[b, 0] -= per_length * d0
        force[b, 1] -= per_length * d1
        force[b, 2] -= per_length * d2
    for m in range(x.shape[0]):
        vx = v[m, 0] + dt * force[m, 0] * inv_mass[m]
        vy = v[m, 1] + dt * force[m, 1] * inv_mass[m]
        vz = v[m, 2] + dt * force[m, 2] * inv_mass[m]
        gap = x[m, 2] - radius
        if gap < CONTACT_THRESHOLD:
            depth = gap + CONTACT_SLOP
            target = -depth / dt if depth > 0.0 else -CONTACT_ERP * depth / dt
            if vz < target:  # the ground pushes; friction at most mu times that push
                normal = target - vz
                vz = target
                sliding = np.sqrt(vx * vx + vy * vy)
                grip = friction * normal
                if sliding <= grip:
                    vx = 0.0
                    vy = 0.0
                else:
                    keep = 1.0 - grip / sliding
                    vx *= keep
                    vy *= keep
        v[m, 0] = vx
        v[m, 1] = vy
        v[m, 2] = vz
        x[m, 0] += dt * vx
        x[m, 1] += dt * vy
        x[m, 2] += dt * vz
        out[m, 0] = x[m, 0]
        out[m, 1] = x[m, 1]
        out[m, 2] = x[m, 2]


@njit(cache=True, error_model="numpy")
def _advance(x, v, rest, first, ends, springs, stiffness, damping, inv_mass, gravity, friction, dt, radius,
             positions, steps, diverged):
    """Advance every candidate ``c`` by ``rest.shape[1]`` steps from global step ``first``.

    ``x``, ``v`` (C, P, 3) hold the state, updated in place; ``rest[c, k]`` are the rest lengths
    during step ``first + k``; ``positions[c, i + 1]`` receives the positions after step i. A
    candidate stops at ``ends[c]`` steps, or (``diverged[c]`` set, ``steps[c]`` where it stopped)
    when at a check a mass moves at DIVERGENCE_SPEED or faster, or NaN.
    """
    force = np.empty(x.shape[1:])
    for c in range(rest.shape[0]):
        for k in range(rest.shape[1]):
            i = first + k
            if diverged[c] or i >= ends[c]:
                break
            if i % DIVERGENCE_CHECK_EVERY == 0 and _too_fast(v[c], DIVERGENCE_SPEED):
                diverged[c] = True
                break
            _physics_step(x[c], v[c], rest[c, k], springs, stiffness, damping, inv_mass, gravity, friction, dt,
                          radius, force, positions[c, i + 1])
            steps[c] = i + 1


@njit(cache=True, error_model="numpy")
def _play(x, v, t_mid, targets, t_per, periodic, fades, natural, springs, stiffness, damping, inv_mass, gravity,
          friction, dt, radius, positions, steps, diverged):
    """Whole motions of time-based mass-spring BSR controllers (:mod:`bsr_gym.controllers.mass_spring_bsr`):
    candidate c's rules have midpoints ``t_mid[c]`` (R,) and targets ``targets[c]`` (R, S). The rest
    lengths are computed here, step by step, as ``MassSpringBSR.rest_length_commands`` computes
    them (nearest midpoint in phase, ties to the lower rule; a first-order lag toward its targets
    in closed form over each run of one rule; tested equal), instead of an array of them.
    ``fades[j - 1]`` is the lag's decay after j steps of a run, computed by numpy, as that method does."""
    n_steps = positions.shape[1] - 1
    n_rules, n_springs = targets.shape[1], targets.shape[2]
    force = np.empty(x.shape[1:])
    rest = np.empty(n_springs)
    held = np.empty(n_springs)  # the command when the current run began
    for c in range(x.shape[0]):
        rule, run = -1, 0
        held[:] = natural
        for i in range(n_steps):
            phase = (i * dt) % t_per
            best, nearest = np.inf, 0
            for r in range(n_rules):
                distance = abs(phase - t_mid[c, r])
                if periodic:
                    distance = min(distance, t_per - distance)
                if distance < best:
                    best, nearest = distance, r
            if nearest != rule:
                if rule >= 0:
                    held[:] = rest
                rule, run = nearest, 0
            run += 1
            fade = fades[run - 1]
            for s in range(n_springs):
                rest[s] = targets[c, rule, s] + (held[s] - targets[c, rule, s]) * fade
            if i % DIVERGENCE_CHECK_EVERY == 0 and _too_fast(v[c], DIVERGENCE_SPEED):
                diverged[c] = True
                break
            _physics_step(x[c], v[c], rest, springs, stiffness, damping, inv_mass, gravity, friction, dt, radius,
                          force, positions[c, i + 1])
            steps[c] = i + 1



class NumbaMassSpring:
    """The mass-spring engine without PyBullet: simulates a batch of motions of one lattice.

    The interface of :class:`bsr_gym.sim.mass_spring.MassSpringBody` (``simulate``,
    ``simulate_batch``, ``motion``, ``start``, ``masses``, ``time_step``), so the envs, the tasks
    and the per-step twins use either, plus :meth:`play_batch`, which computes a time-based
    controller's commands inside the compiled loop.
    """

    def __init__(self, spec: MassSpringSpec, config: PhysicsConfig = PhysicsConfig()) -> None:
        self.spec, self.config = spec, config
        self.start = spec.start_positions
        self.masses = np.full(len(self.start), spec.mass)
        # the lattice and world constants, in the order the compiled loops take them: made once,
        # not at every physics step of a per-step twin
        friction = spec.friction * config.ground_friction  # PyBullet multiplies the two (tested)
        self.constants = (np.array(spec.springs, dtype=np.int64), spec.stiffness, spec.damping, 1.0 / self.masses,
                          config.gravity, friction, config.time_step, spec.radius)

    @property
    def time_step(self) -> float:
        return self.config.time_step

    def simulate(self, rest_lengths: np.ndarray, timed: bool = False) -> MassSpringTrajectory:
        """One motion from the start state; ``rest_lengths[k]`` holds during step k."""
        return self.simulate_batch(np.asarray(rest_lengths)[None])[0]

    def simulate_batch(self, rest_lengths: np.ndarray) -> list[MassSpringTrajectory]:
        """Motions of every candidate of ``rest_lengths`` (C, n_steps, n_springs), one call."""
        motion = NumbaMotion(self, rest_lengths.shape[1], candidates=len(rest_lengths))
        motion.run(rest_lengths)
        return motion.trajectories()

    def play_batch(self, genome, vectors: np.ndarray, n_steps: int, timed: bool = False) -> list[MassSpringTrajectory]:
        """Motions of the time-based controllers ``vectors`` (C, D) of ``genome``
        (:class:`bsr_gym.controllers.mass_spring_bsr.MassSpringGenome`), all in one call: their
        commands are computed inside the compiled loop (:func:`_play`)."""
        t_mid, targets = genome.decode_batch(vectors)
        motion = NumbaMotion(self, n_steps, candidates=len(t_mid))
        dt, t_per = self.config.time_step, genome.t_per
        fades = powers(math.exp(-dt / self.spec.actuation_tau), n_steps)
        _play(motion.x, motion.v, t_mid, targets, t_per, t_per < n_steps * dt, fades,
              self.spec.natural_lengths, *self.constants, motion.all_positions, motion.all_steps, motion.all_diverged)
        return motion.trajectories()

    def motion(self, n_steps: int, timed: bool = False) -> "NumbaMotion":
        """A motion to advance a step at a time (the per-step twins)."""
        return NumbaMotion(self, n_steps)


class NumbaMotion:
    """Motions of :class:`NumbaMassSpring` from the start state: all at once (:meth:`run`), or one
    step at a time (:meth:`advance`, the interface of :class:`bsr_gym.sim.mass_spring.MassSpringMotion`)."""

    def __init__(self, engine: NumbaMassSpring, n_steps: int, candidates: int = 1) -> None:
        self.engine, self.n_steps = engine, n_steps
        shape = (candidates,) + engine.start.shape
        self.x = np.broadcast_to(engine.start, shape).copy()
        self.v = np.zeros(shape)
        self.all_positions = np.empty((candidates, n_steps + 1) + engine.start.shape)
        self.all_positions[:, 0] = engine.start
        self.all_steps = np.zeros(candidates, np.int64)
        self.all_diverged = np.zeros(candidates, np.bool_)
        self.ends = np.full(candidates, n_steps, np.int64)
        self.fell = False  # a lattice has no fall (the per-step twins ask every motion)
        self._fitted: dict = {}
        self.kinematics = CompiledKinematics  # as MassSpringMotion's attribute

    def run(self, rest_lengths: np.ndarray, first: int = 0) -> None:
        """Steps ``first .. first + len`` of every candidate under ``rest_lengths`` (C, len, S)."""
        _advance(self.x, self.v, np.ascontiguousarray(rest_lengths, dtype=float), first, self.ends,
                 *self.engine.constants, self.all_positions, self.all_steps, self.all_diverged)

    # the one-motion interface of MassSpringMotion (candidate 0)
    @property
    def steps(self) -> int:
        return int(self.all_steps[0])

    @property
    def positions(self) -> np.ndarray:
        return self.all_positions[0]

    @property
    def diverged(self) -> bool:
        return bool(self.all_diverged[0])

    @property
    def ended(self) -> bool:
        return self.diverged or self.steps >= self.n_steps

    def advance(self, rest_lengths: np.ndarray) -> bool:
        """One physics step with these rest lengths; True when the motion has ended."""
        if not self.ended:
            self.run(np.asarray(rest_lengths, float)[None, None], self.steps)
        return self.ended

    def trajectory(self, candidate: int = 0) -> MassSpringTrajectory:
        """The positions of one candidate so far (a view)."""
        steps = int(self.all_steps[candidate])
        return MassSpringTrajectory(self.all_positions[candidate, : steps + 1], self.engine.masses,
                                    self.engine.time_step, bool(self.all_diverged[candidate]),
                                    self._fitted if candidate == 0 else {}, self.kinematics)

    def trajectories(self) -> list[MassSpringTrajectory]:
        return [self.trajectory(c) for c in range(len(self.all_steps))]
