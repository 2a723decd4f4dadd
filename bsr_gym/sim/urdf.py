"""A robot from a URDF file on PyBullet, simulated under the same motion loop as the rod figures.

PyBullet loads the URDF (its links, masses, inertias, meshes and collision shapes). The joints a
:class:`UrdfSpec` drives follow the controller's targets through PyBullet's position motors,
whose gains and torque limits the character sets; every other joint is fixed or left free.
The body offers what :class:`bsr_gym.sim.articulated.ArticulatedMotion`, the senses, the pushes
and the renderer use of an :class:`ArticulatedBody`, so every task, scenario and controller
works on it unchanged.
"""
from __future__ import annotations

import numpy as np

from bsr_gym.engines import pybullet as p
from bsr_gym.characters.urdf import UrdfSpec
from bsr_gym.sim.articulated import Figure, FigureState
from bsr_gym.sim.world import World


class UrdfBody(Figure):
    """Loads a :class:`UrdfSpec`'s robot into a :class:`World`, standing in its rest pose."""

    def __init__(self, world: World, spec: UrdfSpec) -> None:
        self.world, self.spec = world, spec
        c = world.client
        flags = (p.URDF_USE_INERTIA_FROM_FILE if spec.inertia_from_file else 0) | (
            0 if world.visuals else p.URDF_IGNORE_VISUAL_SHAPES)  # meshes only where frames are drawn
        self.drawable = world.visuals
        self.id = p.loadURDF(spec.urdf, basePosition=(0.0, 0.0, 1.0), useFixedBase=False, flags=flags, physicsClientId=c)
        n = p.getNumJoints(self.id, physicsClientId=c)
        info = [p.getJointInfo(self.id, j, physicsClientId=c) for j in range(n)]
        joint_index = {i[1].decode(): i[0] for i in info}
        link_index = {i[12].decode(): i[0] for i in info}
        link_index[p.getBodyInfo(self.id, physicsClientId=c)[0].decode()] = -1
        self.joints = [joint_index[j.name] for j in spec.joints]
        self.max_torque = [j.max_torque for j in spec.joints]
        self._gains = dict(positionGains=[spec.position_gain] * len(self.joints),
                           velocityGains=[spec.velocity_gain] * len(self.joints))
        self.rod_links = list(range(n))  # every link (the senses' centre of mass)
        self._foot_links = [link_index[foot] for foot in spec.feet]
        self.contacts = [(link, np.zeros(3)) for link in self._foot_links]  # the senses' contact points
        for link in [-1, *range(n)]:
            p.changeDynamics(self.id, link, lateralFriction=spec.friction, linearDamping=0.0, angularDamping=0.0,
                             jointDamping=0.0, physicsClientId=c)
        # PyBullet's default velocity motors off: driven joints get position motors every step
        p.setJointMotorControlArray(self.id, list(range(n)), p.VELOCITY_CONTROL, forces=[0.0] * n, physicsClientId=c)
        self.masses = np.array([p.getDynamicsInfo(self.id, link, physicsClientId=c)[0] for link in [-1, *range(n)]])
        # the rest pose, lowered until the lowest point of any link touches the ground
        rest = spec.rest_angles
        self.show_pose((0.0, 0.0, 1.0), (0, 0, 0, 1), rest)
        lowest = min(p.getAABB(self.id, link, physicsClientId=c)[0][2] for link in [-1, *range(n)])
        self.start_position = (0.0, 0.0, 1.0 - lowest)
        self.show_pose(self.start_position, (0, 0, 0, 1), rest)
        self.rest_com_height = float(self.center_of_mass()[2])
        zeros = np.zeros(len(self.joints))
        self.rest = FigureState(self.start_position, (0, 0, 0, 1), tuple(spec.start_velocity), (0, 0, 0),
                                rest.copy(), zeros, rest.copy())

    def actuate(self, target: np.ndarray, q: np.ndarray, qd: np.ndarray) -> None:
        """Set the position motors of the next step toward ``target``."""
        p.setJointMotorControlArray(self.id, self.joints, p.POSITION_CONTROL, targetPositions=target.tolist(),
                                    forces=self.max_torque, physicsClientId=self.world.client, **self._gains)

    def foot_positions(self) -> np.ndarray:
        """World positions (feet, 3) of the soles: under each foot link's centre, at the lowest
        point of its collision shapes (z: height above the ground), as the last step left them."""
        soles = self._soles()
        if not self.world.terrain.flat:
            soles[:, 2] -= self.world.terrain.height_at(soles[:, :2])
        return soles

    def _soles(self) -> np.ndarray:
        c = self.world.client
        states = p.getLinkStates(self.id, self._foot_links, physicsClientId=c)
        return np.array([(s[0][0], s[0][1], p.getAABB(self.id, link, physicsClientId=c)[0][2])
                         for s, link in zip(states, self._foot_links)])

    def contact_positions(self, base_position, base_orientation, angles) -> np.ndarray:
        """World positions (feet, 3) of the feet's soles in a pose (analysis; poses the robot)."""
        self.show_pose(base_position, base_orientation, angles)
        return self._soles()

    sole_positions = contact_positions  # a robot's contact points are its feet's soles
