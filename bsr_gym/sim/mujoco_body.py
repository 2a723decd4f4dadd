"""An articulated figure on MuJoCo: the same character, controllers, senses and motion loop.

:class:`MujocoBody` offers what the envs, tasks, scenarios and per-step twins use of a PyBullet
:class:`bsr_gym.sim.articulated.ArticulatedBody` (its state, centre of mass, feet, pushes,
senses and :meth:`MujocoBody.motion`), so ``backend="mujoco"`` changes the engine and nothing
else. The model is :func:`bsr_gym.sim.mjcf.figure_xml`. A motion samples, checks falls and
checks divergence every 10 steps as PyBullet's does (:class:`MujocoMotion`); an open-loop batch
of time-based controllers can instead run in MuJoCo's threads (:func:`rollout_batch`).

Where the engines differ (they need not agree to the digit; benchmarks/mujoco_agreement.py
measures how far they rank controllers alike): MuJoCo's contacts are soft (a 0.02 s spring-damper
in the constraint, a little penetration), PyBullet's rigid with a 10-iteration projected
Gauss-Seidel solve; MuJoCo's Newton solver, PyBullet's Featherstone. Both integrate with
semi-implicit Euler at the same step.
"""
from __future__ import annotations

import time

import mujoco
import numpy as np

from bsr_gym.characters.articulated import ArticulatedSpec
from bsr_gym.scenarios import Ground
from bsr_gym.sim.mjcf import figure_xml
from bsr_gym.sim.rods import CHECK_EVERY, DIVERGENCE_JOINT_SPEED, FigureState, Records, Simulates
from bsr_gym.sim.senses import Senses

_BAD = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)


def _xyzw(wxyz) -> tuple:
    return (float(wxyz[1]), float(wxyz[2]), float(wxyz[3]), float(wxyz[0]))


def _matrix(xyzw) -> np.ndarray:
    out = np.empty(9)
    mujoco.mju_quat2Mat(out, np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]], float))
    return out.reshape(3, 3)


class MujocoWorld:
    """The settings and ground a MuJoCo figure is built on (the model itself, ground and figure in
    one, is compiled by the body). Mirrors :class:`bsr_gym.sim.world.World`: ``config``,
    ``terrain``, ``step_seconds`` (time inside ``mj_step``, timed motions only), ``close``."""

    def __init__(self, config, gui: bool = False, ground: Ground | None = None, visuals: bool = True) -> None:
        if gui:
            raise ValueError("gui=True is PyBullet's window; on the mujoco backend watch a motion with render_mode or "
                             "`bsr-gym replay --html`")
        self.config, self.gui, self.visuals = config, False, visuals
        self.terrain = ground if ground is not None else Ground()
        self.step_seconds = 0.0

    def close(self) -> None:
        pass


class MujocoBody(Simulates):
    """An :class:`ArticulatedSpec` compiled into a MuJoCo model, with one ``MjData`` it moves."""

    drawable = False  # frames come from MuJoCo's renderer (not built yet; `bsr-gym replay --html` draws any engine)

    def __init__(self, world: MujocoWorld, spec: ArticulatedSpec) -> None:
        self.world, self.spec = world, spec
        self.xml = figure_xml(spec, world.config, world.terrain)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        names = spec.angle_names
        self.qpos = np.array([m.joint(n).qposadr[0] for n in names])  # joint angles in the spec's order
        self.dofs = np.array([m.joint(n).dofadr[0] for n in names])
        self.actuators = np.array([m.actuator(n).id for n in names])
        self.bodies = np.array([m.body(r.name).id for r in spec.rods])  # root first
        self.masses = m.body_mass[self.bodies].copy()
        self._mass_share = self.masses / self.masses.sum()
        self.root = int(self.bodies[0])
        feet = [spec.contact_points[k] for k in spec.foot_indices]
        self.foot_sites = np.array([m.site(f"{r}@{f:g}").id for r, f in feet], int)
        self.contact_geoms = np.array([m.geom(f"{r}@{f:g}").id for r, f in spec.contact_points], int)
        root = spec.rods[0]
        self.start_position = tuple(float(v) for v in (np.array(root.start) + np.array(root.end)) / 2)
        centres = np.array([np.array(r.start) + r.vector / 2 for r in spec.rods])
        self.rest_com_height = float(self.masses @ centres[:, 2] / self.masses.sum())
        n = spec.n_angles
        self.rest = FigureState(self.start_position, (0, 0, 0, 1), tuple(spec.start_velocity), (0, 0, 0),
                                np.zeros(n), np.zeros(n), np.zeros(n))
        self.restore(self.rest)

    # -- state ---------------------------------------------------------------------------------
    def restore(self, state: FigureState) -> None:
        """Put the figure in ``state`` with nothing kept from the motion before (the solver's warm
        start, forces, warnings): every motion starts so."""
        mujoco.mj_resetData(self.model, self.data)
        self.set_state(state)

    def set_state(self, state: FigureState) -> None:
        d = self.data
        d.qpos[0:3] = state.base_position
        x, y, z, w = state.base_orientation
        d.qpos[3:7] = (w, x, y, z)
        d.qvel[0:3] = state.base_linear
        d.qvel[3:6] = _matrix(state.base_orientation).T @ np.asarray(state.base_angular, float)  # MuJoCo's: body frame
        d.qpos[self.qpos] = state.angles
        d.qvel[self.dofs] = state.rates
        d.ctrl[self.actuators] = state.command
        mujoco.mj_forward(self.model, d)

    def get_state(self, command: np.ndarray) -> FigureState:
        d = self.data
        orientation = _xyzw(d.qpos[3:7])
        angular = _matrix(orientation) @ d.qvel[3:6]
        return FigureState(tuple(d.qpos[0:3].tolist()), orientation, tuple(d.qvel[0:3].tolist()), tuple(angular.tolist()),
                           d.qpos[self.qpos].copy(), d.qvel[self.dofs].copy(), np.array(command, float))

    def state_vector(self, state: FigureState) -> np.ndarray:
        """``state`` as MuJoCo's full physics state (``mjSTATE_FULLPHYSICS``), a rollout's start."""
        self.restore(state)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        out = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, out, spec)
        return out

    # -- what the tasks and senses read ---------------------------------------------------------
    def center_of_mass(self) -> np.ndarray:
        """The centre of mass as the last kinematics left it (after :meth:`MujocoMotion.advance`'s checks, or a pose)."""
        return self._mass_share @ self.data.xipos[self.bodies]

    def foot_positions(self) -> np.ndarray:
        soles = self.data.site_xpos[self.foot_sites] - (0.0, 0.0, self.spec.contact_radius)
        if not self.world.terrain.flat:
            soles[:, 2] -= self.world.terrain.height_at(soles[:, :2])
        return soles

    def show_pose(self, base_position, base_orientation, angles) -> None:
        """Put the figure in a pose (analysis; the next motion restores its own start)."""
        d = self.data
        d.qpos[0:3] = base_position
        x, y, z, w = base_orientation
        d.qpos[3:7] = (w, x, y, z)
        d.qpos[self.qpos] = angles
        mujoco.mj_kinematics(self.model, d)

    def contact_positions(self, base_position, base_orientation, angles) -> np.ndarray:
        """World positions (k, 3) of the spec's contact points in a pose (analysis; poses the figure)."""
        self.show_pose(base_position, base_orientation, angles)
        return self.data.geom_xpos[self.contact_geoms].copy()

    def sole_positions(self, base_position, base_orientation, angles) -> np.ndarray:
        return self.contact_positions(base_position, base_orientation, angles)[self.spec.foot_indices] - (
            0.0, 0.0, self.spec.contact_radius)

    # -- what a motion does --------------------------------------------------------------------
    def change_velocity(self, dv) -> None:
        """Add ``dv`` to the root's linear velocity (a push; the links follow through the joints)."""
        self.data.qvel[0:3] += dv

    def apply_force(self, force) -> None:
        """Apply ``force`` (N, world frame) at the root's centre of mass during the next step."""
        self.data.xfrc_applied[self.root, 0:3] += force

    def senses(self) -> MujocoSenses:
        return MujocoSenses(self)

    def motion(self, start: FigureState, n_steps: int, stop_on_fall: bool = True, timed: bool = False,
               record_every: int = 0, track_feet: bool = False, kicks: dict | None = None) -> MujocoMotion:
        return MujocoMotion(self, start, n_steps, stop_on_fall, timed, record_every, track_feet, kicks)


class MujocoMotion(Records):
    """One motion of a :class:`MujocoBody`, a physics step at a time: the interface, samples and
    checks of :class:`bsr_gym.sim.articulated.ArticulatedMotion`."""

    def __init__(self, body: MujocoBody, start: FigureState, n_steps: int, stop_on_fall: bool = True,
                 timed: bool = False, record_every: int = 0, track_feet: bool = False, kicks: dict | None = None) -> None:
        body.restore(start)
        self.body, self.n_steps, self.stop_on_fall, self.record_every = body, n_steps, stop_on_fall, record_every
        self.kicks = kicks or {}
        self.track_feet = track_feet
        self.model, self.data = body.model, body.data
        self.feet = [body.foot_positions()] if track_feet else []
        self.timed = timed
        self.dt = body.world.config.time_step
        self.fall_z = body.spec.fall_height * body.start_position[2]
        d = self.data
        self.samples = [(0, body.center_of_mass(), tuple(d.qpos[0:3].tolist()), _xyzw(d.qpos[3:7]))]
        self.poses = [(start.base_position, start.base_orientation, start.angles)] if record_every else []
        self.steps = 0
        self.fell = self.diverged = self.ended = False
        self.target = start.command

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles and rates now."""
        return self.data.qpos[self.body.qpos], self.data.qvel[self.body.dofs]

    def advance(self, target: np.ndarray, q: np.ndarray, qd: np.ndarray) -> bool:
        """One physics step toward ``target`` (the position actuators' PD law). Returns True when
        the motion has ended: the step count reached, a fall (when stopping on falls) or a divergence."""
        body, m, d = self.body, self.model, self.data
        self.target = target
        kicked = self.steps in self.kicks
        if kicked:
            self.kicks[self.steps]()
        d.ctrl[body.actuators] = target
        if self.timed:
            start = time.perf_counter()
            mujoco.mj_step(m, d)
            body.world.step_seconds += time.perf_counter() - start
        else:
            mujoco.mj_step(m, d)
        if kicked:
            d.xfrc_applied[:] = 0.0  # a force lasts one step, as PyBullet's does
        self.steps = i = self.steps + 1
        if self.record_every and i % self.record_every == 0:
            self.poses.append((tuple(d.qpos[0:3].tolist()), _xyzw(d.qpos[3:7]), d.qpos[body.qpos].copy()))
        if i % CHECK_EVERY == 0 or i == self.n_steps:
            mujoco.mj_kinematics(m, d)  # mj_step leaves the kinematics of the state before its integration
            position, orientation = tuple(d.qpos[0:3].tolist()), _xyzw(d.qpos[3:7])
            self.samples.append((i, body.center_of_mass(), position, orientation))
            if self.track_feet:
                self.feet.append(body.foot_positions())
            bad = any(d.warning[w].number for w in _BAD)  # MuJoCo resets a blown-up state; that is a divergence
            if bad or not np.abs(d.qvel[body.dofs]).max() < DIVERGENCE_JOINT_SPEED or not np.isfinite(position).all():
                self.diverged = self.ended = True
                return True
            x, y = orientation[0], orientation[1]
            if 1.0 - 2.0 * (x * x + y * y) < body.spec.fall_tilt_cos or position[2] < self.fall_z:
                self.fell = True
                self.ended = self.stop_on_fall
        self.ended = self.ended or i == self.n_steps
        return self.ended


class MujocoSenses(Senses):
    """The senses of a :class:`MujocoBody`: the same quantities, ranges and filter as PyBullet's;
    a contact sphere's force is the normal force MuJoCo's solver found for its contacts."""

    def __init__(self, body: MujocoBody) -> None:
        super().__init__(body)
        self._sphere_of = {int(g): k for k, g in enumerate(body.contact_geoms)}
        self._wrench = np.empty(6)

    def _measure(self, raw: np.ndarray, first: bool) -> None:
        body = self.body
        m, d = body.model, body.data
        mujoco.mj_kinematics(m, d)
        rotation = d.xmat[body.root].reshape(3, 3)
        raw[0] = body._mass_share @ d.xipos[body.bodies, 2]
        raw[1:4] = rotation.T @ d.qvel[0:3]
        raw[4:7] = d.qvel[3:6]  # the free joint's angular velocity is in the root's frame already
        raw[7:10] = rotation[2]
        n = self.n_contacts
        force = raw[10 : 10 + n]
        force[:] = 0.0
        if first:
            return
        for i in range(d.ncon):
            contact = d.contact[i]
            k = self._sphere_of.get(int(contact.geom1), self._sphere_of.get(int(contact.geom2)))
            if k is not None:
                mujoco.mj_contactForce(m, d, i, self._wrench)
                force[k] += self._wrench[0]
