"""The mechanics of a rod figure that no engine owns: its rods' inertias, its PD gains, the state
a motion continues from and the samples it leaves. The PyBullet body (:mod:`bsr_gym.sim.articulated`)
and the MuJoCo body (:mod:`bsr_gym.sim.mujoco_body`) are built from the same numbers here.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
DIVERGENCE_JOINT_SPEED = 95.0  # rad/s: no limb turns that fast physically; PyBullet clamps joints at 100 (maxJointVelocity)
CHECK_EVERY = 10  # steps between fall/divergence checks and recorded samples


def blew_up(rates: np.ndarray, position) -> bool:
    """A motion's divergence check: a joint turning at DIVERGENCE_JOINT_SPEED or faster, or NaN."""
    return not np.abs(rates).max() < DIVERGENCE_JOINT_SPEED or not np.isfinite(position).all()


def fallen(spec, position, orientation, fall_z: float) -> bool:
    """A motion's fall check: the root's up axis tilted past the spec's ``fall_tilt_cos`` (R[2, 2]
    of its quaternion x, y, z, w), or the root below ``fall_z``."""
    up_z = 1.0 - 2.0 * (orientation[0] ** 2 + orientation[1] ** 2)
    return up_z < spec.fall_tilt_cos or position[2] < fall_z


@dataclass
class FigureState:
    """Everything needed to continue a motion exactly: body state and commanded angles."""

    base_position: tuple
    base_orientation: tuple
    base_linear: tuple
    base_angular: tuple
    angles: np.ndarray
    rates: np.ndarray
    command: np.ndarray


@dataclass
class ArticulatedTrajectory:
    """Samples every ``CHECK_EVERY`` steps (and at the start and end) of one motion."""

    times: np.ndarray  # (m,) s
    com: np.ndarray  # (m, 3) centre of mass
    root_position: np.ndarray  # (m, 3)
    root_orientation: np.ndarray  # (m, 4) quaternions x, y, z, w
    steps: int
    fell: bool
    diverged: bool
    final: FigureState | None
    poses: list = field(default_factory=list)  # (base position, base orientation, angles) for rendering
    feet: np.ndarray | None = None  # (m, feet, 3) soles (lowest points) of the feet at the samples, when tracked


def rod_inertia(rod) -> tuple[float, float, float]:
    """Principal inertia of a solid cylinder; the inertial frame's z runs along the rod."""
    m, r, length = rod.mass, rod.radius, rod.length
    across = m * (3 * r * r + length * length) / 12
    return (across, across, m * r * r / 2)


def _inertia_about(rod, pivot: np.ndarray, axis: np.ndarray) -> float:
    """Inertia of one rod about the line through ``pivot`` along the unit ``axis``."""
    u = rod.vector / rod.length
    across, _, along = rod_inertia(rod)
    cos2 = float(u @ axis) ** 2
    arm = (np.array(rod.start) + rod.vector / 2) - pivot
    return along * cos2 + across * (1 - cos2) + rod.mass * float(arm @ arm - (arm @ axis) ** 2)


def _subtree_inertia(rods, joint_rod: int, axis) -> float:
    """Rest-pose inertia of rod ``joint_rod`` and its descendants about its joint's ``axis``."""
    names = {rods[joint_rod].name}
    for rod in rods[joint_rod + 1:]:  # parents come first, so one pass collects the subtree
        if rod.parent in names:
            names.add(rod.name)
    pivot, a = np.array(rods[joint_rod].start, float), np.array(axis, float)
    total = 0.0
    for rod in rods:
        if rod.name in names:
            total += _inertia_about(rod, pivot, a)
    return total


def _parent_damping_cap(rods, joint_rod: int, axis, dt: float) -> float:
    """Largest explicit damping gain of one joint axis that its parent rod alone can take.

    An explicit damper pulls on both rods it joins. A light parent that holds several joints (Bob's
    pelvis: the waist and both hips, 0.04 kg m^2 about the pitch axis) is kicked by all of them at
    once, and their dampers diverge into step-to-step chatter when their sum exceeds 2 I / dt for
    that rod's own inertia I (measured: the hip torque alternated +-150 N m every step). Each joint
    gets an equal share of I / dt, half the bound.
    """
    rod = rods[joint_rod]
    parent = next(r for r in rods if r.name == rod.parent)
    attached = sum(r.parent == parent.name for r in rods) + (parent.parent is not None)
    return _inertia_about(parent, np.array(rod.start, float), np.array(axis, float)) / dt / attached


def depth_first(rods, index) -> list[int]:
    """Non-root rod indices in depth-first order, children in spec order."""
    children: dict[int, list[int]] = {i: [] for i in range(len(rods))}
    for i, rod in enumerate(rods[1:], 1):
        children[index[rod.parent]].append(i)
    order, stack = [], list(reversed(children[0]))
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(children[i]))
    return order


def orientation_along(vector: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) turning the z axis onto ``vector`` (capsules, and rods' inertial frames)."""
    vector = np.asarray(vector, float)
    return tuple(Rotation.align_vectors([vector / np.linalg.norm(vector)], [[0.0, 0.0, 1.0]])[0].as_quat())


def pd_gains(spec, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(kp, kd, max_torque) of every joint angle, in the spec's angle order, at time step ``dt``
    (the caps are explained in :class:`bsr_gym.characters.ArticulatedSpec`)."""
    rods = spec.rods
    torque = np.repeat([r.max_torque for r in rods[1:]], 2).astype(float)
    inertia = np.array([_subtree_inertia(rods, i, AXES[axis]) for i, rod in enumerate(rods[1:], 1) for axis in rod.axes])
    kp = np.minimum(torque / spec.saturation, 0.1 * inertia / dt**2)
    parent_cap = np.array([_parent_damping_cap(rods, i, AXES[axis], dt) for i, rod in enumerate(rods[1:], 1)
                           for axis in rod.axes])
    kd = np.minimum(np.minimum(kp * spec.damping_time, 0.08 * inertia / dt), parent_cap)
    return kp, kd, torque


class Simulates:
    """What every figure's body shares whatever its engine: a whole motion, run by the body's own
    :meth:`motion` (a subclass defines it) a physics step at a time."""

    def soles_in(self, poses) -> np.ndarray:
        """The soles' world positions (poses, feet, 3) in each recorded pose (analysis; poses the
        figure): its ``sole_positions`` pose by pose (an engine may batch it)."""
        return np.array([self.sole_positions(*pose) for pose in poses]).reshape(len(poses), -1, 3)

    def simulate(self, commands: np.ndarray | None, start: FigureState, stop_on_fall: bool = True,
                 timed: bool = False, record_every: int = 0, policy=None, n_steps: int | None = None,
                 track_feet: bool = False, kicks: dict | None = None) -> ArticulatedTrajectory:
        """Run from ``start`` with ``commands[k]`` (target joint angles) during step k.

        A closed-loop controller instead passes ``commands=None``, ``n_steps`` and ``policy``, a
        callable ``policy(k, angles) -> target angles`` called every step, where ``angles()``
        reads the joint angles now (a controller that senses at a lower rate reads them only then).
        ``record_every`` > 0 also keeps the pose every that many steps (for rendering);
        ``track_feet`` the feet's positions at every sample (for a task that counts steps);
        ``kicks`` the pushes of a scenario (:func:`bsr_gym.sim.pushes.push_schedule`).
        """
        n_steps = len(commands) if commands is not None else int(n_steps)
        motion = self.motion(start, n_steps, stop_on_fall, timed, record_every, track_feet, kicks)
        advance, angles = motion.advance, motion.angles
        if policy is None:
            for i in range(n_steps):
                if advance(commands[i]):
                    break
        else:
            for i in range(n_steps):
                if advance(policy(i, angles)):
                    break
        return motion.trajectory()


class Records:
    """What every engine's motion shares: its samples with their checks, and the trajectory of
    them (a subclass keeps ``samples`` of (step, centre of mass, root position, root
    orientation), ``poses``, ``feet``, and the flags)."""

    def sample(self, i: int, position, orientation, rates: np.ndarray, reset: bool = False) -> bool:
        """Keep the sample of step ``i`` (the body's kinematics are those of now) and check it:
        True when the motion diverged here (``reset``: the engine reset a blown-up state); a fall
        sets ``fell``, and ends the motion when it stops on falls."""
        body = self.body
        self.samples.append((i, body.center_of_mass(), position, orientation))
        if self.track_feet:
            self.feet.append(body.foot_positions())
        if reset or blew_up(rates, position):
            self.diverged = self.ended = True
            return True
        if fallen(body.spec, position, orientation, self.fall_z):
            self.fell = True
            self.ended = self.stop_on_fall
        return False

    def trajectory(self, with_final: bool = True) -> ArticulatedTrajectory:
        """The samples so far (every ``CHECK_EVERY`` steps, the start and the last step), and
        the state to continue from (``with_final``, unless diverged)."""
        samples = self.samples
        final = self.body.get_state(self.target) if with_final and not self.diverged else None
        return ArticulatedTrajectory(
            times=np.array([s[0] for s in samples]) * self.dt, com=np.array([s[1] for s in samples]),
            root_position=np.array([s[2] for s in samples]), root_orientation=np.array([s[3] for s in samples]),
            steps=samples[-1][0], fell=self.fell, diverged=self.diverged, final=final, poses=self.poses,
            feet=np.array(self.feet) if self.track_feet else None)
