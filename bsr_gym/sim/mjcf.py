"""An :class:`ArticulatedSpec` (and its ground) as an MJCF model, for the MuJoCo backend.

The figure is the one PyBullet builds (:mod:`bsr_gym.sim.articulated`), number for number:

- each rod is a body whose frame sits at its joint (the root's at its centre), axes aligned with
  the world in the rest pose; its two-angle joint is two hinges in that body, theta then psi
  (MuJoCo turns a body by its joints in order, each about its axis after the ones before: the
  same composition as PyBullet's revolute joint on a massless link);
- its mass and inertia are a solid cylinder's (:func:`bsr_gym.sim.rods.rod_inertia`) in a frame
  whose z runs along the rod; the root's principal frame is the world's, as PyBullet's base
  inertia is given there;
- only the contact spheres collide, and only with the ground (contype 1 against conaffinity 1;
  self-collision off, as in PyBullet); friction is the character's times the ground's, the
  product PyBullet forms (MuJoCo takes the larger of two geoms' coefficients, so the ground's
  own is 0);
- joints follow the same PD law: a position actuator per angle is ``kp (target - q) - kv qd``,
  clipped to the joint's torque (:func:`bsr_gym.sim.rods.pd_gains`), explicit under the Euler
  integrator as the torques computed for PyBullet are;
- bumps are the same static boxes;
- each rod is also drawn as a capsule that neither collides nor weighs (MuJoCo's own renderer,
  where frames are drawn without PyBullet).

A motion reads what it records off MjData (sites mark the contact spheres' centres), so the
model has no sensors: they would be computed at every step, in the hot loop.
"""
from __future__ import annotations

import numpy as np

from bsr_gym.characters.articulated import ArticulatedSpec
from bsr_gym.scenarios import Ground
from bsr_gym.sim.rods import AXES, orientation_along, pd_gains, rod_inertia


def _v(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _wxyz(xyzw) -> str:
    x, y, z, w = xyzw
    return _v((w, x, y, z))


def figure_xml(spec: ArticulatedSpec, config, ground: Ground) -> str:
    """The MJCF text of ``spec`` standing on ``ground`` under ``config`` (a :class:`PhysicsConfig`)."""
    rods = spec.rods
    index = {r.name: i for i, r in enumerate(rods)}
    root_origin = (np.array(rods[0].start) + np.array(rods[0].end)) / 2
    children: dict[int, list[int]] = {i: [] for i in range(len(rods))}
    for i, rod in enumerate(rods[1:], 1):
        children[index[rod.parent]].append(i)
    kp, kd, torque = pd_gains(spec, config.time_step)
    friction = spec.friction * config.ground_friction

    def origin(i: int) -> np.ndarray:
        return root_origin if i == 0 else np.array(rods[i].start, float)

    def body(i: int, depth: int) -> list[str]:
        rod, pad = rods[i], "  " * depth
        position = origin(i) - (origin(index[rod.parent]) if i else 0.0)
        lines = [f'{pad}<body name="{rod.name}" pos="{_v(position)}">']
        if i == 0:
            lines.append(f'{pad}  <freejoint name="root"/>')
            lines.append(f'{pad}  <inertial pos="0 0 0" mass="{float(rod.mass)!r}" diaginertia="{_v(rod_inertia(rod))}"/>')
        else:
            for angle, axis in zip(("theta", "psi"), rod.axes):
                lines.append(f'{pad}  <joint name="{rod.name}.{angle}" type="hinge" axis="{_v(AXES[axis])}"/>')
            centre = np.array(rod.start) + rod.vector / 2 - origin(i)
            lines.append(f'{pad}  <inertial pos="{_v(centre)}" quat="{_wxyz(orientation_along(rod.vector))}" '
                         f'mass="{float(rod.mass)!r}" diaginertia="{_v(rod_inertia(rod))}"/>')
        a, b = np.array(rod.start) - origin(i), np.array(rod.end) - origin(i)
        lines.append(f'{pad}  <geom name="{rod.name}" type="capsule" fromto="{_v(a)} {_v(b)}" size="{float(rod.radius)!r}" '
                     f'contype="0" conaffinity="0" group="1" rgba="0.85 0.6 0.25 1"/>')  # drawn only
        for f in rod.contacts:
            offset = np.array(rod.start) + f * rod.vector - origin(i)
            lines.append(f'{pad}  <geom name="{rod.name}@{f:g}" type="sphere" size="{float(spec.contact_radius)!r}" '
                         f'pos="{_v(offset)}" contype="1" conaffinity="0" condim="3" friction="{float(friction)!r} 0 0"/>')
            lines.append(f'{pad}  <site name="{rod.name}@{f:g}" pos="{_v(offset)}" size="{float(spec.contact_radius)!r}"/>')
        for child in children[i]:
            lines += body(child, depth + 1)
        lines.append(f"{pad}</body>")
        return lines

    angle_names = spec.angle_names
    actuators = [f'    <position name="{name}" joint="{name}" kp="{g!r}" kv="{d!r}" forcelimited="true" '
                 f'forcerange="{-t!r} {t!r}"/>' for name, g, d, t in zip(angle_names, kp.tolist(), kd.tolist(),
                                                                          torque.tolist())]
    return world_xml(spec.name, config, ground, body(0, 2), actuators)


def world_xml(name: str, config, ground: Ground, bodies: list[str] = (), actuators: list[str] = (),
              integrator: str = "Euler") -> str:
    """The MJCF text of a world: the physics settings, the ground (a plane and the bumps' boxes,
    which touch what has contype 1) and the light and floor texture frames are drawn with, around
    the lines of ``bodies`` and ``actuators``."""
    blocks = []
    if not ground.flat:
        centres, half = ground.blocks()
        blocks = [f'    <geom type="box" pos="{_v(c)}" size="{_v(h)}" contype="0" conaffinity="1" friction="0 0 0"/>'
                  for c, h in zip(centres, half)]
    return "\n".join([
        f'<mujoco model="{name}">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{config.time_step!r}" gravity="0 0 {-config.gravity!r}" integrator="{integrator}" '
        f'iterations="{max(config.solver_iterations, 1)}"/>',
        "  <asset>",
        '    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.8 0.8 0.8" rgb2="0.6 0.6 0.6"/>',
        '    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>',
        "  </asset>",
        "  <worldbody>",
        '    <light directional="true" pos="0 0 5" dir="0.3 0.3 -1"/>',
        '    <geom name="ground" type="plane" size="0 0 1" contype="0" conaffinity="1" friction="0 0 0" material="grid"/>',
        *blocks,
        *bodies,
        "  </worldbody>",
        *(["  <actuator>", *actuators, "  </actuator>"] if actuators else []),
        "</mujoco>",
    ])
