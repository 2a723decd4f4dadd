"""A simulated motion as a scene for the browser viewer: shapes, keyframes, traces and metrics.

A scene is plain JSON data (:func:`motion_scene`): what the figure is made of (capsules, boxes
and spheres fixed in its links' centre-of-mass frames, or a lattice's masses and springs), the
simulated state every frame at 30 fps (each link's position and quaternion, or each mass's
position), the centre of mass and the soles of the feet every frame, every footfall, and per
segment its controller, fitness and fitness terms. Segments play one after another with the
prelude semantics of ``bsr-gym compose``: each starts where the one before left the figure.
Everything is read from the simulator's state, so the viewer shows what was simulated: on
PyBullet its figure as it moved; on MuJoCo the poses MuJoCo recorded, put on PyBullet's figure of
the same character to read its shapes, link frames and soles.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from bsr_gym.engines import pybullet as p
from bsr_gym.engines import require_pybullet
from bsr_gym.envs import is_articulated
from bsr_gym.envs.base import BSREnv
from bsr_gym.render import RENDER_FPS, steps_per_frame
from bsr_gym.sim.rods import orientation_along
from bsr_gym.sim.articulated import ArticulatedBody

SCENE_VERSION = 1
DECIMALS = 4  # 0.1 mm and 1e-4 of a quaternion: finer than a pixel, and a 20 s walk stays under 1 MB
FIGURE_COLOR = "#d99a40"
_SHAPE_KINDS = {} if p is None else {p.GEOM_SPHERE: "sphere", p.GEOM_BOX: "box", p.GEOM_CAPSULE: "capsule",
                                     p.GEOM_CYLINDER: "cylinder"}
_POSE_EVERY = 2  # physics steps between poses: footfalls are found as bsr_gym.metrics finds them


@dataclass(frozen=True)
class Segment:
    """One controller of a scene: ``label`` names it in the viewer (a shipped name or a path)."""

    label: str
    env_id: str
    x: np.ndarray
    env_kwargs: dict


def motion_scene(segments: Sequence[Segment], title: str = "", fps: int = RENDER_FPS,
                 own_prelude: bool = True) -> dict[str, Any]:
    """The scene of one controller or of several played one after another (articulated figures
    only: a mass-spring lattice takes no prelude). The first segment starts after its own
    ``prelude`` (as it was found), or with ``own_prelude=False`` from the rest pose (as ``bsr-gym
    compose`` plays it); each later one where the one before left the figure. Raises ValueError for
    an empty list, a mass-spring env in a sequence, or an env with ``scenarios`` (the viewer shows
    one motion)."""
    if not segments:
        raise ValueError("a scene needs at least one controller")
    require_pybullet("the 3D viewer (it reads the motion off PyBullet's figure)")
    for segment in segments:
        if problem := unviewable(segment.env_id):
            raise ValueError(f"{segment.label}: {problem}")
        if "scenarios" in segment.env_kwargs:
            raise ValueError(f"{segment.label}: the viewer shows one motion; play it without scenarios=")
    if not is_articulated(segments[0].env_id):
        if len(segments) > 1:
            raise ValueError(f"{segments[0].env_id}: a mass-spring lattice plays one controller, not a sequence")
        return _mass_spring_scene(segments[0], title, fps)
    return _articulated_scene(segments, title, fps, own_prelude)


def unviewable(env_id: str) -> str | None:
    """Why the viewer cannot show controllers of ``env_id``, or None."""
    entry = gym.spec(env_id).entry_point
    if entry.startswith("bsr_gym.envs.policy_search"):
        return f"the viewer plays BSR controllers, not neural policies ({env_id})"
    if entry.startswith("bsr_gym.envs.per_step"):
        return f"{env_id} is a per-step twin; the viewer plays controller vectors"
    return None


def _rounded(values) -> list:
    return np.round(np.asarray(values, float), DECIMALS).tolist()


def _scores(fitness: float, info: dict) -> dict[str, float]:
    terms = {k: float(v) for k, v in info.items() if np.ndim(v) == 0 and isinstance(v, (int, float, np.number, bool))}
    return {"fitness": float(fitness), **terms}


def figure_shapes(body) -> list[dict]:
    """The shapes of a simulated figure, each fixed in one link's centre-of-mass frame (``link``
    -1 is the root): a rod figure's capsules, a URDF robot's collision primitives (meshes are left
    out: the viewer draws no meshes)."""
    if isinstance(body, ArticulatedBody):
        rods = body.spec.rods
        shapes = [{"link": -1, "kind": "capsule", "radius": rods[0].radius, "length": rods[0].length,
                   # the root's frame is the world's turned nowhere; a link's runs along its rod
                   "position": [0.0, 0.0, 0.0], "quaternion": list(orientation_along(rods[0].vector))}]
        shapes += [{"link": link, "kind": "capsule", "radius": rod.radius, "length": rod.length,
                    "position": [0.0, 0.0, 0.0], "quaternion": [0.0, 0.0, 0.0, 1.0]}
                   for rod, link in zip(rods[1:], body.rod_links)]
        return shapes
    c, shapes = body.world.client, []
    for link in [-1, *range(p.getNumJoints(body.id, physicsClientId=c))]:
        for data in p.getCollisionShapeData(body.id, link, physicsClientId=c):
            kind = _SHAPE_KINDS.get(data[2])
            if kind is None:
                continue
            d = data[3]
            size = ({"radius": d[0]} if kind == "sphere" else {"size": list(d)} if kind == "box"
                    else {"radius": d[1], "length": d[0]})
            shapes.append({"link": link, "kind": kind, **size, "position": list(data[5]), "quaternion": list(data[6])})
    return shapes


def _link_frames(body, links: list[int]) -> np.ndarray:
    """(len(links), 7): position and quaternion of each link's centre-of-mass frame now."""
    c = body.world.client
    out = np.empty((len(links), 7))
    states = dict(zip([k for k in links if k >= 0],
                      p.getLinkStates(body.id, [k for k in links if k >= 0], computeForwardKinematics=True,
                                      physicsClientId=c)))
    for row, link in enumerate(links):
        position, orientation = (p.getBasePositionAndOrientation(body.id, physicsClientId=c) if link < 0
                                 else states[link][:2])
        out[row, :3], out[row, 3:] = position, orientation
    return out


def articulated_play(segment: Segment, prelude: Sequence[np.ndarray], fps: int = RENDER_FPS) -> dict[str, Any]:
    """One segment of an articulated scene, played after ``prelude`` (controller vectors): its
    shapes, frames, centre of mass, feet, footfalls (times from its own start) and scores. It
    depends on nothing else, so the studio caches it by the controllers it follows."""
    from bsr_gym.metrics import foot_events

    kwargs = {k: v for k, v in segment.env_kwargs.items() if k != "prelude"}
    env = gym.make(segment.env_id, prelude=list(prelude), record_poses=_POSE_EVERY, **kwargs)
    try:
        if not isinstance(env.unwrapped, BSREnv):
            raise ValueError(f"{segment.label}: {segment.env_id} is a per-step twin; the viewer plays controller vectors")
        env.reset(seed=0)
        _, fitness, _, _, info = env.step(np.asarray(segment.x, float))
        inner = env.unwrapped
        # on MuJoCo, PyBullet's figure of the same character in each pose MuJoCo recorded
        body, trajectory, dt = inner.drawn_figure(), inner.last_trajectory, inner.world.config.time_step
        shapes = figure_shapes(body)
        links = sorted({shape["link"] for shape in shapes})
        every, pose_dt = max(1, steps_per_frame(dt, fps) // _POSE_EVERY), _POSE_EVERY * dt
        has_feet = bool(inner.character.foot_indices)
        footfalls, feet, frames, com = [], [], [], []
        if has_feet:
            events, steps = foot_events(body, trajectory, pose_dt)
            footfalls = [{"time": e.time, "foot": e.foot, "position": _rounded(e.position)} for e in events]
            info = {**info, "footfalls": len(events), "alternating_forward_footfalls": steps}
        for pose in trajectory.poses[::every]:
            if has_feet:
                feet.append(_rounded(body.sole_positions(*pose)))  # poses the figure too
            else:
                body.show_pose(*pose)
            frames.append(_rounded(_link_frames(body, links).ravel()))
            com.append(_rounded(body.center_of_mass()))
    finally:
        env.close()
    for shape in shapes:  # the frame row of each shape's link
        shape["link"] = links.index(shape["link"])
        shape["color"] = FIGURE_COLOR
    return {"shapes": shapes, "n_links": len(links), "frame_time": every * pose_dt, "frames": frames, "com": com,
            "feet": feet or None, "footfalls": footfalls,
            "segment": {"label": segment.label, "env_id": segment.env_id,
                        "seconds": (len(trajectory.poses) - 1) * pose_dt, **_scores(fitness, info)}}


def assemble(plays: Sequence[dict[str, Any]], title: str, fps: int = RENDER_FPS) -> dict[str, Any]:
    """The scene of articulated plays one after another (:func:`articulated_play`)."""
    frames, com, feet, footfalls, parts, elapsed = [], [], [], [], [], 0.0
    for play in plays:
        parts.append({**play["segment"], "first_frame": len(frames), "frames": len(play["frames"]),
                      "start_time": elapsed})
        footfalls += [{**fall, "time": elapsed + fall["time"]} for fall in play["footfalls"]]
        frames += play["frames"]
        com += play["com"]
        feet += play["feet"] or []
        elapsed += play["segment"]["seconds"]
    first = plays[0]
    return {"version": SCENE_VERSION, "kind": "articulated", "title": title, "fps": fps,
            "frame_time": first["frame_time"], "shapes": first["shapes"], "n_links": first["n_links"],
            "frames": frames, "com": com, "feet": feet or None, "footfalls": footfalls, "segments": parts}


def _articulated_scene(segments: Sequence[Segment], title: str, fps: int, own_prelude: bool) -> dict[str, Any]:
    prelude = list(segments[0].env_kwargs.get("prelude", ())) if own_prelude else []
    plays = []
    for segment in segments:
        plays.append(articulated_play(segment, prelude, fps))
        prelude.append(np.asarray(segment.x, float))
    return assemble(plays, title or segments[0].label, fps)


def _mass_spring_scene(segment: Segment, title: str, fps: int) -> dict[str, Any]:
    env = gym.make(segment.env_id, **segment.env_kwargs)
    env.reset(seed=0)
    _, fitness, _, _, info = env.step(np.asarray(segment.x, float))
    inner = env.unwrapped
    trajectory, spec = inner.last_trajectory, inner.character
    every = steps_per_frame(inner.physics.time_step, fps)
    positions = trajectory.positions[::every]
    env.close()
    part = {"label": segment.label, "env_id": segment.env_id, "first_frame": 0, "frames": len(positions),
            "start_time": 0.0, "seconds": (len(trajectory.positions) - 1) * inner.physics.time_step,
            **_scores(fitness, info)}
    return {"version": SCENE_VERSION, "kind": "mass_spring", "title": title or segment.label, "fps": fps,
            "frame_time": every * inner.physics.time_step, "radius": spec.radius,
            "springs": [list(map(int, s)) for s in spec.springs], "frames": [_rounded(x.ravel()) for x in positions],
            "com": [_rounded(c) for c in trajectory.com[::every]], "feet": None, "footfalls": [], "segments": [part]}
