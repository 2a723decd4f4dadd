"""A robot from a URDF file as a character: which joints the BSR controller drives, and how.

Every revolute (or continuous) joint of the URDF becomes one BSR joint angle, in the file's
order; fixed joints stay fixed. The URDF gives the links, masses, shapes and the joints' limits
and efforts; the character says what a URDF cannot: which links are feet, the rest pose, the
range of angles a controller may command (within the joint's limits) and the motor gains.
Settings keyed by joint are matched by shell-style patterns (``"*_knee"``), later keys winning.
Nothing here touches PyBullet: the joints come from the URDF's XML, so genome sizes are known
before a simulator exists.
"""
from __future__ import annotations

import fnmatch
import functools
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class UrdfJoint:
    """One joint the controller drives: its angle range and torque as the URDF and the character set them."""

    name: str
    low: float  # rad, smallest commanded angle
    high: float  # rad
    rest: float  # rad, the angle of the rest pose
    max_torque: float  # N m


@dataclass(frozen=True)
class UrdfSpec:
    """A robot of a URDF file driven by PD motors toward the controller's joint angles.

    ``rest`` (joint pattern -> rad, others 0) is the pose the robot starts in, lowered until its
    lowest link touches the ground. A controller commands each joint within ``rest ± target_range``
    clipped to the joint's URDF limits, or within ``limits`` (pattern -> [low, high]) where given;
    a joint with neither limits in the URDF nor in ``limits`` is an error. ``max_torque``
    (pattern -> N m) overrides the URDF's effort, and is required where the URDF has none.
    The motors are PyBullet's position motors (solved implicitly, stable for light links at the
    1/240 s step where explicit PD on a 0.2 kg shin is not): ``position_gain`` and
    ``velocity_gain`` are PyBullet's (dimensionless error-reduction factors), the torque clipped
    to ``max_torque``. ``feet`` are link names; each foot's sole is the lowest point of that link's
    collision shapes. A fall is the base's up axis tilting more than ``acos(fall_tilt_cos)`` or its
    height dropping below ``fall_height`` times the rest height.
    """

    name: str
    urdf: str  # path of the URDF file (a character file's path is resolved when read)
    feet: tuple[str, ...] = ()
    rest: dict[str, float] = field(default_factory=dict)
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    target_range: float = 0.5  # rad
    max_torque: dict[str, float] = field(default_factory=dict)
    position_gain: float = 0.2
    velocity_gain: float = 1.0
    friction: float = 0.8
    inertia_from_file: bool = True  # False: PyBullet derives inertias from the collision shapes
    fall_height: float = 0.5
    fall_tilt_cos: float = 0.5
    start_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    description: str = ""

    def __post_init__(self) -> None:
        # everything checked now: a bad URDF or setting fails when the character is read, not mid-run
        links = self._links
        for label, patterns in (("rest", self.rest), ("limits", self.limits), ("max_torque", self.max_torque)):
            for pattern in patterns:
                if not any(fnmatch.fnmatchcase(j, pattern) for j in self._revolute):
                    raise ValueError(f"{self.name}: {label} key {pattern!r} matches no revolute joint "
                                     f"(joints: {', '.join(self._revolute)})")
        self._check_files()
        for foot in self.feet:
            if foot not in links:
                raise ValueError(f"{self.name}: foot {foot!r} is not a link of {self.urdf} (links: {', '.join(links)})")
        self.joints

    @functools.cached_property
    def _tree(self):
        try:
            return ElementTree.parse(self.urdf).getroot()
        except (OSError, ElementTree.ParseError) as error:
            raise ValueError(f"{self.name}: cannot read the URDF {self.urdf!r} ({error})") from None

    def _check_files(self) -> None:
        """Every file the URDF names (meshes) is a relative path inside the URDF's folder: a robot
        someone sent cannot make the simulator read files elsewhere on this machine."""
        folder = Path(self.urdf).resolve().parent
        for element in self._tree.iter():
            name = element.get("filename")
            if name is None:
                continue
            target = (folder / name).resolve()
            if Path(name).is_absolute() or "://" in name or not target.is_relative_to(folder):
                raise ValueError(f"{self.name}: the URDF {self.urdf!r} names the file {name!r} outside its folder; "
                                 "a URDF's meshes must be relative paths inside the folder that holds it")

    @functools.cached_property
    def _links(self) -> dict[str, float]:
        """Link name -> mass (kg), in the URDF's order."""
        links = {}
        for link in self._tree.iter("link"):
            mass = link.find("inertial/mass")
            links[link.get("name")] = float(mass.get("value")) if mass is not None else 0.0
        return links

    @functools.cached_property
    def _revolute(self) -> dict[str, ElementTree.Element]:
        return {j.get("name"): j for j in self._tree.iter("joint") if j.get("type") in ("revolute", "continuous")}

    def _setting(self, patterns: dict, joint: str, default=None):
        value = default
        for pattern, v in patterns.items():
            if fnmatch.fnmatchcase(joint, pattern):
                value = v
        return value

    @functools.cached_property
    def joints(self) -> tuple[UrdfJoint, ...]:
        """The driven joints, in the URDF's order."""
        joints = []
        for name, element in self._revolute.items():
            limit = element.find("limit")
            attrs = limit.attrib if limit is not None else {}
            lower, upper = float(attrs.get("lower", 0.0)), float(attrs.get("upper", 0.0))
            rest = float(self._setting(self.rest, name, 0.0))
            given = self._setting(self.limits, name)
            if given is not None:
                low, high = given
            elif element.get("type") == "revolute" and lower < upper:
                if not lower <= rest <= upper:
                    raise ValueError(f"{self.name}: joint {name!r} rests at {rest} outside its URDF limits "
                                     f"[{lower}, {upper}]; set its angle in 'rest'")
                low, high = max(lower, rest - self.target_range), min(upper, rest + self.target_range)
            else:
                raise ValueError(f"{self.name}: joint {name!r} has no limits in the URDF; give them in 'limits'")
            if not low <= rest <= high:
                raise ValueError(f"{self.name}: joint {name!r} rests at {rest} outside its range [{low}, {high}]")
            torque = self._setting(self.max_torque, name, float(attrs.get("effort", 0.0)))
            if not torque > 0:
                raise ValueError(f"{self.name}: joint {name!r} has no effort in the URDF; give it in 'max_torque'")
            joints.append(UrdfJoint(name, float(low), float(high), rest, float(torque)))
        if not joints:
            raise ValueError(f"{self.name}: {self.urdf} has no revolute joints for a controller to drive")
        return tuple(joints)

    @property
    def n_angles(self) -> int:
        return len(self.joints)

    @property
    def angle_limits(self) -> np.ndarray:
        return np.array([(j.low, j.high) for j in self.joints], float)

    @property
    def angle_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def rest_angles(self) -> np.ndarray:
        return np.array([j.rest for j in self.joints], float)

    @property
    def contact_points(self) -> list[tuple[str, float]]:
        """The points whose contacts the senses report: the feet (a URDF names no other)."""
        return [(foot, 1.0) for foot in self.feet]

    @property
    def foot_indices(self) -> list[int]:
        return list(range(len(self.feet)))

    @property
    def total_mass(self) -> float:
        return float(sum(self._links.values()))

    def mirror_angles(self):
        raise ValueError(f"{self.name}: the mirror of a URDF robot's joints is not known; use controller='time'")
