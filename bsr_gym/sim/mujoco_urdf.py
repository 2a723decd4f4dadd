"""A URDF robot on MuJoCo: the same robot file, controllers, tasks and motion loop as on PyBullet.

MuJoCo reads the URDF itself (its links, masses, inertias, joint limits and collision shapes,
meshes included); :func:`robot_model` adds what PyBullet's loading sets: a free base, no joint
damping or friction, every collision shape touching the ground only (no self-collision, as
PyBullet loads a URDF by default), friction as the character's times the ground's, and a motor
per driven joint.

The motors: PyBullet's position motors (:class:`bsr_gym.characters.UrdfSpec`) are a velocity
constraint solved each step, asking the joint for ``position_gain (target - q) / dt +
(1 - velocity_gain) qd`` within the torque limit. MuJoCo's nearest is a position actuator,
``kp (target - q) - kv qd`` clipped to the same torque, with the damping implicit
(``integrator="implicitfast"``) so that stiff gains stay stable: ``kv = MOTOR_STIFFNESS M / dt``
for a joint of inertia ``M`` (the diagonal of the mass matrix in the rest pose) reaches
``MOTOR_STIFFNESS / (1 + MOTOR_STIFFNESS)`` of that velocity in one unsaturated step, and
``kp = kv position_gain / dt`` aims it at the same place. ``MOTOR_STIFFNESS = 0.75``: stiffer
motors track PyBullet's closer (under the shipped walks' commands the joints of the two engines
are a mean 0.013-0.029 rad apart over the first 60 steps at 0.75, 0.005-0.007 at 3), but a robot
standing still chatters on its feet from 1.0 on (Mini Cheetah; A1 and Laikago from 1.5), the
load on its feet swinging by 20-70 % of its weight: the stiffness term is explicit.
The engines need not agree to the digit (docs/backends.md
measures how far they rank controllers alike).

Positions are of the base link's frame, where PyBullet's are of its centre of mass (a centimetre
apart on the shipped robots: nothing a task measures).
"""
from __future__ import annotations

import os

import mujoco
import numpy as np

from bsr_gym.characters.urdf import UrdfSpec
from bsr_gym.scenarios import Ground
from bsr_gym.sim.mjcf import world_xml
from bsr_gym.sim.mujoco_body import MujocoBody, MujocoWorld
from bsr_gym.sim.rods import FigureState

ROBOT = "robot/"  # the prefix of the robot's names inside the world model
MOTOR_STIFFNESS = 0.75


def robot_model(spec: UrdfSpec, config, ground: Ground) -> mujoco.MjModel:
    """``spec``'s URDF robot standing free on ``ground`` under ``config``, a position actuator per
    driven joint (gains of 1: :class:`MujocoUrdfBody` sets them from the robot's inertia).

    With ``inertia_from_file=False`` the links keep the URDF's masses and centres of mass and take
    the inertia of their collision shapes (scaled to that mass), as PyBullet does without
    ``URDF_USE_INERTIA_FROM_FILE``; MuJoCo's own option would also take the shapes' masses."""
    model = _world(spec, config, ground, inertia_from_shapes=False).compile()
    if not spec.inertia_from_file:
        shapes = _world(spec, config, ground, inertia_from_shapes=True).compile()
        scale = np.divide(model.body_mass, shapes.body_mass, out=np.zeros(model.nbody), where=shapes.body_mass > 0)
        model.body_inertia[:] = shapes.body_inertia * scale[:, None]
        model.body_iquat[:] = shapes.body_iquat
    return model


def _world(spec: UrdfSpec, config, ground: Ground, inertia_from_shapes: bool) -> mujoco.MjSpec:
    robot = mujoco.MjSpec.from_file(spec.urdf)
    robot.meshdir = os.path.dirname(spec.urdf)  # the URDF's mesh paths are relative to its folder
    robot.compiler.fusestatic = False  # a foot fixed to its shin stays a link of its own
    robot.compiler.discardvisual = True
    robot.compiler.balanceinertia = True  # Mini Cheetah's thighs are not physical inertias; PyBullet zeroes them
    if inertia_from_shapes:
        robot.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE
    friction = spec.friction * config.ground_friction
    for geom in robot.geoms:
        geom.contype, geom.conaffinity, geom.condim = 1, 0, 3
        geom.friction = [friction, 0.0, 0.0]
    for joint in robot.joints:
        joint.damping, joint.stiffness = np.zeros(3), np.zeros(3)  # arrays from MuJoCo 4 on (polynomial terms)
        joint.frictionloss, joint.armature = 0.0, 0.0
    base = robot.worldbody.first_body()
    base.add_freejoint(name="root")
    world = mujoco.MjSpec.from_string(world_xml(spec.name, config, ground, integrator="implicitfast"))
    world.worldbody.add_frame().attach_body(base, ROBOT, "")
    for joint in spec.joints:
        actuator = world.add_actuator(name=joint.name, target=ROBOT + joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=1.0, kv=1.0)
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-joint.max_torque, joint.max_torque]
    return world


class MujocoUrdfBody(MujocoBody):
    """A :class:`UrdfSpec`'s robot compiled into a MuJoCo model, standing in its rest pose: what a
    :class:`MujocoBody` offers (state, motions, senses, rollouts), with the feet as PyBullet's
    :class:`bsr_gym.sim.urdf.UrdfBody` has them (each foot's sole is the lowest point of its
    link's collision shapes)."""

    def __init__(self, world: MujocoWorld, spec: UrdfSpec) -> None:
        self.world, self.spec = world, spec
        self.model = m = robot_model(spec, world.config, world.terrain)
        self.data = d = mujoco.MjData(m)
        self._joints([ROBOT + name for name in spec.angle_names])
        self.bodies = np.arange(1, m.nbody)  # the robot's links, its base first
        self.root = 1
        self.masses = m.body_mass[self.bodies].copy()
        self._mass_share = self.masses / self.masses.sum()
        self._geoms = np.flatnonzero(m.geom_bodyid > 0)
        feet = []
        for foot in spec.feet:
            geoms = np.flatnonzero(m.geom_bodyid == m.body(ROBOT + foot).id)
            if not len(geoms):
                raise ValueError(f"{spec.name}: foot {foot!r} has no collision shape in {spec.urdf}; a foot must touch")
            feet.append(geoms)
        self._foot_bodies = np.array([m.body(ROBOT + foot).id for foot in spec.feet], int)
        self._foot_geoms = np.concatenate(feet)  # every foot's shapes, foot after foot
        self._foot_starts = np.cumsum([0] + [len(g) for g in feet[:-1]])
        self.contact_of_geom = np.full(m.ngeom, -1)  # the senses' contact points: the feet
        for k, geoms in enumerate(feet):
            self.contact_of_geom[geoms] = k
        # the rest pose, lowered until the lowest point of any link touches the ground
        rest = spec.rest_angles
        self.show_pose((0.0, 0.0, 1.0), (0, 0, 0, 1), rest)
        self.start_position = (0.0, 0.0, 1.0 - float(self._bottoms(d, self._geoms).min()))
        self.show_pose(self.start_position, (0, 0, 0, 1), rest)
        self.rest_com_height = float(self.center_of_mass()[2])
        self._set_motor_gains(rest)
        zeros = np.zeros(len(rest))
        self.rest = FigureState(self.start_position, (0, 0, 0, 1), tuple(spec.start_velocity), (0, 0, 0),
                                rest.copy(), zeros, rest.copy())
        self._renderer = None
        self.restore(self.rest)

    def _set_motor_gains(self, pose: np.ndarray) -> None:
        """The actuators' kp and kv from each driven joint's inertia in ``pose`` (see the module)."""
        m, d, spec = self.model, self.data, self.spec
        mujoco.mj_forward(m, d)
        inertia = np.empty((m.nv, m.nv))
        mujoco.mj_fullM(m, d, inertia)
        dofs = np.arange(m.nv)[self.dofs]
        dt = self.world.config.time_step
        kv = MOTOR_STIFFNESS * inertia[dofs, dofs] / dt
        kp = kv * spec.position_gain / dt
        m.actuator_gainprm[self.actuators, 0] = kp
        m.actuator_biasprm[self.actuators, 1] = -kp
        m.actuator_biasprm[self.actuators, 2] = -kv * spec.velocity_gain

    def _bottoms(self, data: mujoco.MjData, geoms: np.ndarray) -> np.ndarray:
        """The lowest z of each geom's bounding box in the world, as the last kinematics left it."""
        m = self.model
        rotation = data.geom_xmat[geoms].reshape(-1, 3, 3)
        centre, half = m.geom_aabb[geoms, :3], m.geom_aabb[geoms, 3:]
        up = rotation[:, 2]  # each geom axis's world z
        return data.geom_xpos[geoms, 2] + np.einsum("gj,gj->g", up, centre) - np.einsum("gj,gj->g", np.abs(up), half)

    def foot_positions(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """The soles (feet, 3): under each foot link's centre of mass, at the lowest point of its
        collision shapes (z: above the ground), as the last kinematics of ``data`` left them."""
        d = self.data if data is None else data
        soles = d.xipos[self._foot_bodies].copy()
        soles[:, 2] = np.minimum.reduceat(self._bottoms(d, self._foot_geoms), self._foot_starts)
        if not self.world.terrain.flat:
            soles[:, 2] -= self.world.terrain.height_at(soles[:, :2])
        return soles

    def contact_positions(self, base_position, base_orientation, angles) -> np.ndarray:
        """The feet's soles in a pose (analysis; poses the robot): a robot's contact points are its feet."""
        self.show_pose(base_position, base_orientation, angles)
        return self.foot_positions()

    sole_positions = contact_positions
