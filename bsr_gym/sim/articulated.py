"""An articulated figure on PyBullet: one multibody built from any :class:`ArticulatedSpec`.

Each rod's two-angle joint is two revolute joints (theta, then psi) with a massless link between
them; the rod is the second link, its frame at the joint, its inertia that of a solid cylinder.
Only the contact spheres collide (with the ground; self-collision is off): the rods themselves
have no collision shape, so PyBullet tests just the contact pairs a real figure would use.

Joints are driven by PD torques computed here and applied in TORQUE_CONTROL (PyBullet's default
velocity motors disabled): per step one getJointStates, a few numpy operations and one
setJointMotorControlArray. POSITION_CONTROL motors, solved as constraints inside
stepSimulation, measured 2-4 times slower (benchmarks/bench_articulated.py).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from bsr_gym.engines import pybullet as p
from bsr_gym.characters.articulated import ArticulatedSpec
from bsr_gym.sim.rods import (  # noqa: F401  (the state and trajectory are imported from here too)
    AXES, CHECK_EVERY, DIVERGENCE_JOINT_SPEED, ArticulatedTrajectory, FigureState, Records, Simulates, depth_first,
    orientation_along, pd_gains, rod_inertia)
from bsr_gym.sim.senses import PybulletSenses
from bsr_gym.sim.world import World


def _in_world(origin, orientation, offset: np.ndarray) -> np.ndarray:
    """World position of a point at ``offset`` in a frame at ``origin`` with ``orientation`` (quaternion)."""
    return np.asarray(origin) + np.array(p.getMatrixFromQuaternion(orientation)).reshape(3, 3) @ offset


class Figure(Simulates):
    """What every simulated figure shares (rods or a URDF robot): state, centre of mass, poses and
    the motion loop. A subclass sets ``world``, ``spec``, ``id``, ``joints`` (the driven joints in
    the controller's order), ``rod_links``, ``masses`` (root first), ``start_position``, ``rest``,
    and defines ``actuate``, ``foot_positions`` and ``sole_positions`` (the soles in a given pose)."""

    drawable = True  # has the shapes a frame shows

    def restore(self, state: FigureState) -> None:
        """Put the figure in ``state`` with no contact remembered from the motion before (every
        motion starts so): PyBullet warm-starts its solver from kept contact impulses, so a figure
        whose feet touch where they last touched would inherit them and the same controller give
        another motion (saveState/restoreState keeps them too). Lifting it clear and running
        collision detection drops them."""
        c = self.world.client
        p.resetBasePositionAndOrientation(self.id, (0.0, 0.0, 100.0), (0, 0, 0, 1), physicsClientId=c)
        p.performCollisionDetection(physicsClientId=c)
        self.set_state(state)

    def set_state(self, state: FigureState) -> None:
        c = self.world.client
        p.resetBasePositionAndOrientation(self.id, state.base_position, state.base_orientation, physicsClientId=c)
        p.resetBaseVelocity(self.id, state.base_linear, state.base_angular, physicsClientId=c)
        for j, q, qd in zip(self.joints, state.angles.tolist(), state.rates.tolist()):
            p.resetJointState(self.id, j, q, qd, physicsClientId=c)

    def get_state(self, command: np.ndarray) -> FigureState:
        c = self.world.client
        position, orientation = p.getBasePositionAndOrientation(self.id, physicsClientId=c)
        linear, angular = p.getBaseVelocity(self.id, physicsClientId=c)
        states = p.getJointStates(self.id, self.joints, physicsClientId=c)
        return FigureState(position, orientation, linear, angular, np.array([s[0] for s in states]),
                           np.array([s[1] for s in states]), np.array(command, float))

    def center_of_mass(self) -> np.ndarray:
        c = self.world.client
        points = [p.getBasePositionAndOrientation(self.id, physicsClientId=c)[0]]
        points += [s[0] for s in p.getLinkStates(self.id, self.rod_links, physicsClientId=c)]
        return self.masses @ np.array(points) / self.masses.sum()

    def motion(self, start: FigureState, n_steps: int, stop_on_fall: bool = True, timed: bool = False,
               record_every: int = 0, track_feet: bool = False, kicks: dict | None = None) -> ArticulatedMotion:
        """A motion of this figure from ``start``, to drive a physics step at a time."""
        return ArticulatedMotion(self, start, n_steps, stop_on_fall, timed, record_every, track_feet, kicks)

    def senses(self) -> PybulletSenses:
        """The physical senses of this figure, for the sensor controller and the per-step twin."""
        return PybulletSenses(self)

    def change_velocity(self, dv) -> None:
        """Add ``dv`` to the root's linear velocity (a push; the links follow through the joints)."""
        c = self.world.client
        linear, angular = p.getBaseVelocity(self.id, physicsClientId=c)
        p.resetBaseVelocity(self.id, np.add(linear, dv).tolist(), angular, physicsClientId=c)

    def apply_force(self, force) -> None:
        """Apply ``force`` (N, world frame) at the root's centre of mass during the next step."""
        c = self.world.client
        at = p.getBasePositionAndOrientation(self.id, physicsClientId=c)[0]
        p.applyExternalForce(self.id, -1, force, at, p.WORLD_FRAME, physicsClientId=c)

    def link_frame(self, link: int) -> tuple[tuple, tuple]:
        """World position and orientation of a link's frame now (-1: the root)."""
        c = self.world.client
        if link == -1:
            return p.getBasePositionAndOrientation(self.id, physicsClientId=c)
        state = p.getLinkState(self.id, link, computeForwardKinematics=True, physicsClientId=c)
        return state[4], state[5]

    def show_pose(self, base_position, base_orientation, angles) -> None:
        """Put the figure in a pose, at rest (for rendering and analysis; the next motion resets it).
        One call for all joints: the analysis of a motion poses it every other step."""
        c = self.world.client
        p.resetBasePositionAndOrientation(self.id, base_position, base_orientation, physicsClientId=c)
        angles = np.asarray(angles).tolist()
        p.resetJointStatesMultiDof(self.id, self.joints, [[q] for q in angles], [[0.0]] * len(angles),
                                   physicsClientId=c)


class ArticulatedBody(Figure):
    """Builds an :class:`ArticulatedSpec` in a :class:`World` and simulates it under commands."""

    def __init__(self, world: World, spec: ArticulatedSpec) -> None:
        self.world, self.spec = world, spec
        c = world.client
        rods = spec.rods
        index = {r.name: i for i, r in enumerate(rods)}
        root = rods[0]
        root_origin = (np.array(root.start) + np.array(root.end)) / 2

        def frame_origin(i: int) -> np.ndarray:
            return root_origin if i == 0 else np.array(rods[i].start, float)

        self.frame_origin = frame_origin  # rest-pose world position of each rod's link frame

        def contact_shape(i: int) -> int:
            rod = rods[i]
            if not rod.contacts:
                return -1
            offsets = [tuple(np.array(rod.start) + f * rod.vector - frame_origin(i)) for f in rod.contacts]
            return p.createCollisionShapeArray(
                [p.GEOM_SPHERE] * len(offsets), radii=[spec.contact_radius] * len(offsets),
                collisionFramePositions=offsets, physicsClientId=c)

        def visual_shape(i: int) -> int:
            """A capsule along the rod, for rendering only."""
            rod = rods[i]
            center = np.array(rod.start) + rod.vector / 2 - frame_origin(i)
            return p.createVisualShape(
                p.GEOM_CAPSULE, radius=rod.radius, length=max(rod.length - 2 * rod.radius, 1e-3),
                visualFramePosition=tuple(center), visualFrameOrientation=orientation_along(rod.vector),
                rgbaColor=(0.85, 0.6, 0.25, 1.0), physicsClientId=c)

        masses, shapes, visuals, positions, parents, axes, inertial_pos, inertial_orn = [], [], [], [], [], [], [], []
        rod_link: dict[int, int] = {}  # spec rod index -> its (0-based) link index
        # PyBullet stores links depth first, so build them in that order to keep our indices.
        for i in depth_first(rods, index):
            rod = rods[i]
            parent = index[rod.parent]
            parent_link = 0 if parent == 0 else rod_link[parent] + 1  # 1-based, 0 = base
            center = np.array(rod.start) + rod.vector / 2 - frame_origin(i)
            along = orientation_along(rod.vector)
            # the massless link between theta and psi, then the rod
            masses += [0.0, rod.mass]
            shapes += [-1, contact_shape(i)]
            visuals += [-1, visual_shape(i)]
            positions += [tuple(frame_origin(i) - frame_origin(parent)), (0.0, 0.0, 0.0)]
            parents += [parent_link, len(masses) - 1]
            axes += [AXES[rod.axes[0]], AXES[rod.axes[1]]]
            inertial_pos += [(0.0, 0.0, 0.0), tuple(center)]
            inertial_orn += [(0.0, 0.0, 0.0, 1.0), tuple(along)]
            rod_link[i] = len(masses) - 1
        self.rod_links = [rod_link[i] for i in range(1, len(rods))]
        # per spec contact point: the link carrying it (-1: the root) and its offset in that link's frame
        self.contacts = [(-1 if index[name] == 0 else self.rod_links[index[name] - 1],
                          np.array(rods[index[name]].start) + f * rods[index[name]].vector - frame_origin(index[name]))
                         for name, f in spec.contact_points]
        self._foot_links = [self.contacts[k][0] for k in spec.foot_indices]
        self._foot_offsets = [self.contacts[k][1] for k in spec.foot_indices]
        n = len(masses)
        self.start_position = tuple(root_origin)
        self._multibody = dict(
            baseMass=root.mass, baseCollisionShapeIndex=contact_shape(0), baseVisualShapeIndex=visual_shape(0),
            basePosition=self.start_position, baseOrientation=(0, 0, 0, 1),
            linkMasses=masses, linkCollisionShapeIndices=shapes, linkVisualShapeIndices=visuals,
            linkPositions=positions, linkOrientations=[(0, 0, 0, 1)] * n,
            linkInertialFramePositions=inertial_pos, linkInertialFrameOrientations=inertial_orn,
            linkParentIndices=parents, linkJointTypes=[p.JOINT_REVOLUTE] * n, linkJointAxis=axes,
            physicsClientId=c)
        # joint indices in the spec's angle order: theta then psi of rods[1], rods[2], ...
        self.joints = [j for link in self.rod_links for j in (link - 1, link)]
        self.id = self._create()
        built = [p.getJointInfo(self.id, j, physicsClientId=c)[16] + 1 for j in range(n)]
        if built != parents:
            raise RuntimeError(f"{spec.name}: PyBullet reordered the links ({built} != {parents})")
        self.kp, self.kd, self.max_torque = pd_gains(spec, world.config.time_step)
        self.masses = np.array([r.mass for r in rods])
        centers = np.array([np.array(r.start) + r.vector / 2 for r in rods])
        self.rest_com_height = float(self.masses @ centers[:, 2] / self.masses.sum())
        self.rest = FigureState(self.start_position, (0, 0, 0, 1), tuple(spec.start_velocity), (0, 0, 0),
                                np.zeros(n), np.zeros(n), np.zeros(n))


    def _create(self) -> int:
        """The PyBullet multibody of the figure, in the rest pose, its velocity motors off."""
        c, spec = self.world.client, self.spec
        body = p.createMultiBody(**self._multibody)
        p.changeDynamics(body, -1, localInertiaDiagonal=rod_inertia(spec.rods[0]), lateralFriction=spec.friction,
                         linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        for rod, link in zip(spec.rods[1:], self.rod_links):
            p.changeDynamics(body, link, localInertiaDiagonal=rod_inertia(rod), lateralFriction=spec.friction,
                             linearDamping=0.0, angularDamping=0.0, jointDamping=0.0, physicsClientId=c)
        p.setJointMotorControlArray(body, self.joints, p.VELOCITY_CONTROL, forces=[0.0] * len(self.joints),
                                    physicsClientId=c)
        return body

    def actuate(self, target: np.ndarray, q: np.ndarray, qd: np.ndarray) -> None:
        """Set the joint torques of the next step: explicit PD toward ``target``, clipped."""
        torque = self.kp * (target - q)
        torque -= self.kd * qd
        np.minimum(np.maximum(torque, -self.max_torque, out=torque), self.max_torque, out=torque)  # np.clip, cheaper
        p.setJointMotorControlArray(self.id, self.joints, p.TORQUE_CONTROL, forces=torque.tolist(),
                                    physicsClientId=self.world.client)

    def foot_positions(self) -> np.ndarray:
        """World positions (feet, 3) of the soles, the lowest points of the feet's contact spheres
        (z: height above the ground), as the last step left them."""
        states = p.getLinkStates(self.id, self._foot_links, physicsClientId=self.world.client)
        centres = [_in_world(s[4], s[5], offset) for s, offset in zip(states, self._foot_offsets)]
        soles = np.array(centres) - (0.0, 0.0, self.spec.contact_radius)
        if not self.world.terrain.flat:
            soles[:, 2] -= self.world.terrain.height_at(soles[:, :2])
        return soles

    def sole_positions(self, base_position, base_orientation, angles) -> np.ndarray:
        """World positions (feet, 3) of the soles, the lowest points of the feet, in a pose (analysis;
        poses the figure): the feet's links only, in one call."""
        self.show_pose(base_position, base_orientation, angles)
        if -1 in self._foot_links:  # a foot on the root rod
            frames = [self.link_frame(link) for link in self._foot_links]
        else:
            frames = [s[4:6] for s in p.getLinkStates(self.id, self._foot_links, computeForwardKinematics=True,
                                                      physicsClientId=self.world.client)]
        centres = [_in_world(*frame, offset) for frame, offset in zip(frames, self._foot_offsets)]
        return np.array(centres) - (0.0, 0.0, self.spec.contact_radius)

    def soles_in(self, poses) -> np.ndarray:
        """:meth:`sole_positions` of each pose in ``poses``, as (poses, feet, 3): the figure posed
        and its feet's frames read in a loop, the offsets turned into the world in one batch (the
        footfall analysis of a 20 s motion poses it 5,000 times)."""
        if -1 in self._foot_links or not poses:
            return super().soles_in(poses)
        c, links, joints = self.world.client, self._foot_links, self.joints
        zero = [[0.0]] * len(joints)
        frames = []
        for base_position, base_orientation, angles in poses:
            p.resetBasePositionAndOrientation(self.id, base_position, base_orientation, physicsClientId=c)
            p.resetJointStatesMultiDof(self.id, joints, [[q] for q in np.asarray(angles).tolist()], zero,
                                       physicsClientId=c)
            frames.append([s[4] + s[5] for s in p.getLinkStates(self.id, links, computeForwardKinematics=True,
                                                                physicsClientId=c)])
        frames = np.array(frames)  # (poses, feet, 7): position, then orientation (x, y, z, w)
        offsets = np.array(self._foot_offsets)
        turned = Rotation.from_quat(frames[:, :, 3:].reshape(-1, 4)).apply(np.tile(offsets, (len(poses), 1)))
        return frames[:, :, :3] + turned.reshape(frames.shape[0], len(links), 3) - (0.0, 0.0, self.spec.contact_radius)

    def contact_positions(self, base_position, base_orientation, angles) -> np.ndarray:
        """World positions (k, 3) of the spec's contact points in a pose (analysis; poses the figure)."""
        self.show_pose(base_position, base_orientation, angles)
        points = []
        for link, offset in self.contacts:
            origin, orientation = self.link_frame(link)
            points.append(_in_world(origin, orientation, offset))
        return np.array(points)

class ArticulatedMotion(Records):
    """One motion of an :class:`ArticulatedBody`, a physics step at a time.

    The one-step envs (:meth:`ArticulatedBody.simulate`) and the per-step twins drive the same
    object, so both make the same PyBullet calls in the same order and see the same samples,
    fall checks and divergence checks: a motion is bit for bit the same motion either way.
    Per step: :meth:`advance` with the target angles (a closed-loop controller reads
    :meth:`angles` first; the step reuses that reading).
    """

    def __init__(self, body: ArticulatedBody, start: FigureState, n_steps: int, stop_on_fall: bool = True,
                 timed: bool = False, record_every: int = 0, track_feet: bool = False, kicks: dict | None = None) -> None:
        body.restore(start)
        self.kicks = kicks or {}
        self.body, self.n_steps, self.stop_on_fall, self.record_every = body, n_steps, stop_on_fall, record_every
        self.track_feet = track_feet
        self.feet = [body.foot_positions()] if track_feet else []
        c = self.client = body.world.client
        self._step = body.world.stepper(timed)
        self.dt = body.world.config.time_step
        self.fall_z = body.spec.fall_height * body.start_position[2]
        position, orientation = p.getBasePositionAndOrientation(body.id, physicsClientId=c)
        self.samples = [(0, body.center_of_mass(), position, orientation)]
        self.poses = [(start.base_position, start.base_orientation, start.angles)] if record_every else []
        self.steps = 0  # physics steps done
        self.fell = self.diverged = self.ended = False
        self.target = start.command
        self._read = None  # the joint state read since the last step (by angles() or a recorded pose), if any

    def angles(self) -> np.ndarray:
        """Joint angles now; the next :meth:`advance` uses this reading (one PyBullet call less)."""
        if self._read is None:
            self._read = self.read()
        return self._read[0]

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles and rates now (transposed by zip: half the cost of an array of pairs, every step)."""
        angles, rates = list(zip(*p.getJointStates(self.body.id, self.body.joints, physicsClientId=self.client)))[:2]
        return np.array(angles), np.array(rates)

    def advance(self, target: np.ndarray, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> bool:
        """One physics step under PD torques toward ``target`` from the joint state now (``q, qd``
        if :meth:`read` just gave them). Returns True when the motion has ended: the step count
        reached, a fall (when stopping on falls) or a divergence."""
        if q is None:
            q, qd = self._read if self._read is not None else self.read()
        self._read = None
        body, c = self.body, self.client
        self.target = target
        if self.steps in self.kicks:
            self.kicks[self.steps]()
        body.actuate(target, q, qd)
        self._step()
        self.steps = i = self.steps + 1
        if self.record_every and i % self.record_every == 0:
            self._read = angles, _ = self.read()  # the next step's reading too: nothing moves in between
            self.poses.append((*p.getBasePositionAndOrientation(body.id, physicsClientId=c), angles))
        if i % CHECK_EVERY == 0 or i == self.n_steps:
            position, orientation = p.getBasePositionAndOrientation(body.id, physicsClientId=c)
            if self.sample(i, position, orientation, qd):
                return True
        self.ended = self.ended or i == self.n_steps
        return self.ended
