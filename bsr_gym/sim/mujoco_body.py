"""An articulated figure on MuJoCo: the same character, controllers, senses and motion loop.

:class:`MujocoBody` offers what the envs, tasks, scenarios and per-step twins use of a PyBullet
:class:`bsr_gym.sim.articulated.ArticulatedBody` (its state, centre of mass, feet, pushes,
senses and :meth:`MujocoBody.motion`), so ``backend="mujoco"`` changes the engine and nothing
else. The model is :func:`bsr_gym.sim.mjcf.figure_xml`. A motion samples, checks falls and
checks divergence every 10 steps as PyBullet's does (:class:`MujocoMotion`); an open-loop batch
of time-based controllers can instead run in MuJoCo's threads
(:class:`bsr_gym.sim.mujoco_rollouts.Rollouts`).

Where the engines differ (they need not agree to the digit; benchmarks/mujoco_agreement.py
measures how far they rank controllers alike): MuJoCo's contacts are soft (a 0.02 s spring-damper
in the constraint, a little penetration), PyBullet's rigid with a 10-iteration projected
Gauss-Seidel solve; MuJoCo's Newton solver, PyBullet's Featherstone. Both integrate with
semi-implicit Euler at the same step.
"""
from __future__ import annotations

import logging
import time

import mujoco
import numpy as np

from bsr_gym.characters.articulated import ArticulatedSpec
from bsr_gym.compiled import njit
from bsr_gym.scenarios import Ground
from bsr_gym.sim.mjcf import figure_xml
from bsr_gym.sim.rods import CHECK_EVERY, FigureState, Records, Simulates
from bsr_gym.sim.senses import Senses

def _log_warning(message: str) -> None:
    logging.getLogger("bsr_gym.mujoco").debug("MuJoCo: %s", message)


# MuJoCo's default warning handler appends to MUJOCO_LOG.TXT in the working directory: a folder no
# run was given. A blown-up motion is reported by its divergence instead (the warning counters in
# MjData, read below), so the text goes to a logger, unless the program has a handler of its own.
if mujoco.get_mju_user_warning() is None:
    mujoco.set_mju_user_warning(_log_warning)

_BAD = np.array([mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL],
               dtype=int)


@njit(cache=True)
def _contact_forces(geom, efc_address, efc_force, contact_of, out):
    """Each contact point's normal force into ``out`` (``contact_of``: geom -> contact point, -1 for
    none): per contact of one (a sphere, or a robot foot's shape, against the ground or a bump), the
    sum of its 4 pyramid edges' forces (condim 3), summed per point in contact order (the floats of
    numpy's bincount over them; compiled, as numpy's dozen calls were a sensor motion's largest
    cost outside MuJoCo)."""
    out[:] = 0.0
    for c in range(geom.shape[0]):
        point = max(contact_of[geom[c, 0]], contact_of[geom[c, 1]])
        address = efc_address[c]
        if point >= 0 and address >= 0:
            out[point] += ((efc_force[address] + efc_force[address + 1]) + efc_force[address + 2]) + efc_force[address + 3]


def _xyzw(wxyz) -> tuple:
    return (float(wxyz[1]), float(wxyz[2]), float(wxyz[3]), float(wxyz[0]))


def _matrix(xyzw) -> np.ndarray:
    out = np.empty(9)
    mujoco.mju_quat2Mat(out, np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]], float))
    return out.reshape(3, 3)


def _slice_if_contiguous(indices: list[int]) -> slice | np.ndarray:
    """A slice where the indices run on one by one (copying a slice of MjData's arrays is the cheaper
    read in the hot loop), else the index array."""
    if list(indices) == list(range(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return np.array(indices)


class MujocoWorld:
    """The settings and ground a MuJoCo figure is built on (the model itself, ground and figure in
    one, is compiled by the body). Mirrors :class:`bsr_gym.sim.world.World`: ``config``,
    ``terrain``, ``step_seconds`` (time inside ``mj_step``, timed motions only), ``close``."""

    def __init__(self, config, gui: bool = False, ground: Ground | None = None, visuals: bool = True) -> None:
        if gui:
            raise ValueError("gui=True is PyBullet's window; on the mujoco backend watch a motion through render_mode "
                             "(bsr-gym replay writes it as a GIF)")
        self.config, self.gui, self.visuals = config, False, visuals
        self.terrain = ground if ground is not None else Ground()
        self.step_seconds = 0.0

    def close(self) -> None:
        pass


class MujocoBody(Simulates):
    """An :class:`ArticulatedSpec` compiled into a MuJoCo model, with one ``MjData`` it moves."""

    drawable = False  # frames: PyBullet's renderer in that pose where installed (as every figure), else frame()

    def __init__(self, world: MujocoWorld, spec: ArticulatedSpec) -> None:
        self.world, self.spec = world, spec
        self.xml = figure_xml(spec, world.config, world.terrain)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._joints(spec.angle_names)
        self.bodies = np.array([m.body(r.name).id for r in spec.rods])  # root first
        self.masses = m.body_mass[self.bodies].copy()
        self._mass_share = self.masses / self.masses.sum()
        self.root = int(self.bodies[0])
        feet = [spec.contact_points[k] for k in spec.foot_indices]
        self.foot_sites = np.array([m.site(f"{r}@{f:g}").id for r, f in feet], int)
        self.contact_geoms = np.array([m.geom(f"{r}@{f:g}").id for r, f in spec.contact_points], int)
        self.contact_of_geom = np.full(m.ngeom, -1)  # geom -> the senses' contact point it is (-1: none)
        self.contact_of_geom[self.contact_geoms] = np.arange(len(self.contact_geoms))
        root = spec.rods[0]
        self.start_position = tuple(float(v) for v in (np.array(root.start) + np.array(root.end)) / 2)
        centres = np.array([np.array(r.start) + r.vector / 2 for r in spec.rods])
        self.rest_com_height = float(self.masses @ centres[:, 2] / self.masses.sum())
        n = spec.n_angles
        self.rest = FigureState(self.start_position, (0, 0, 0, 1), tuple(spec.start_velocity), (0, 0, 0),
                                np.zeros(n), np.zeros(n), np.zeros(n))
        self._renderer = None
        self.restore(self.rest)

    def _joints(self, names: list[str]) -> None:
        """Index the driven joints, named in the controller's order, and their actuators (the same order)."""
        m = self.model
        self.qpos = _slice_if_contiguous([m.joint(n).qposadr[0] for n in names])  # joint angles in the spec's order
        self.dofs = _slice_if_contiguous([m.joint(n).dofadr[0] for n in names])
        self.contiguous = isinstance(self.qpos, slice)
        self.actuators = np.arange(m.nu)
        assert [m.actuator(a).trnid[0] for a in self.actuators] == [m.joint(n).id for n in names]

    def frame(self, position, orientation, angles, live: bool = False, size: tuple[int, int] = (240, 320)) -> np.ndarray:
        """(height, width, 3) uint8: the figure in this pose through MuJoCo's offscreen renderer
        (headless through EGL: bsr_gym.engines sets MUJOCO_GL=egl where there is no display), the
        camera following as PyBullet's does. ``live``: it is in that pose now, nothing is moved."""
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(self.model, *size)
            except Exception as error:  # no OpenGL context of any kind here
                raise RuntimeError(f"drawing frames without PyBullet needs MuJoCo's renderer, which found no OpenGL "
                                   f"here ({error}); install PyBullet, or set MUJOCO_GL to a working backend") from None
            self._camera = mujoco.MjvCamera()
            self._camera.azimuth, self._camera.elevation = 130.0, -20.0
            self._camera.distance = 4.0 * self.start_position[2] + 1.0
        if live:
            mujoco.mj_kinematics(self.model, self.data)  # mj_step left the kinematics of the state before it
        else:
            self.show_pose(position, orientation, angles)
        self._camera.lookat[:] = (position[0], position[1], self.start_position[2] * 0.6)
        self._renderer.update_scene(self.data, camera=self._camera)
        return self._renderer.render().copy()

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
    def center_of_mass(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """The centre of mass as the last kinematics of ``data`` (the body's own by default) left it
        (after :meth:`MujocoMotion.advance`'s checks, or a pose)."""
        return self._mass_share @ (self.data if data is None else data).xipos[self.bodies]

    def foot_positions(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """The soles (feet, 3) as the last kinematics of ``data`` left them (z: above the ground)."""
        soles = (self.data if data is None else data).site_xpos[self.foot_sites] - (0.0, 0.0, self.spec.contact_radius)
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
        self.dt = body.world.config.time_step
        self.fall_z = body.spec.fall_height * body.start_position[2]
        d = self.data
        self.samples = [(0, body.center_of_mass(), tuple(d.qpos[0:3].tolist()), _xyzw(d.qpos[3:7]))]
        self.poses = [(start.base_position, start.base_orientation, start.angles)] if record_every else []
        self.steps = 0
        self.fell = self.diverged = self.ended = False
        self.target = start.command
        self._step = self._timed_step if timed else mujoco.mj_step
        # views into MjData's buffers, made once (building one is a good part of a microsecond); the
        # joints' entries are a view only where they run on one by one
        self._ctrl, self._warnings = d.ctrl, d.warning.number
        self._angles, self._rates = (d.qpos[body.qpos], d.qvel[body.dofs]) if body.contiguous else (None, None)

    def _timed_step(self, m, d) -> None:
        start = time.perf_counter()
        mujoco.mj_step(m, d)
        self.body.world.step_seconds += time.perf_counter() - start

    def angles(self) -> np.ndarray:
        """Joint angles now (a copy: an index array copies too)."""
        return self._angles.copy() if self._angles is not None else self.data.qpos[self.body.qpos]

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles and rates now (copies)."""
        rates = self._rates.copy() if self._rates is not None else self.data.qvel[self.body.dofs]
        return self.angles(), rates

    def advance(self, target: np.ndarray, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> bool:
        """One physics step toward ``target`` (the position actuators' PD law: the joint state
        ``q, qd`` is MuJoCo's own, so they are not needed). Returns True when the motion has ended:
        the step count reached, a fall (when stopping on falls) or a divergence."""
        m, d = self.model, self.data
        self.target = target
        kicked = self.steps in self.kicks
        if kicked:
            self.kicks[self.steps]()
        self._ctrl[:] = target
        self._step(m, d)
        if kicked:
            d.xfrc_applied[:] = 0.0  # a force lasts one step, as PyBullet's does
        self.steps = i = self.steps + 1
        if self.record_every and i % self.record_every == 0:
            self.poses.append((tuple(d.qpos[0:3].tolist()), _xyzw(d.qpos[3:7]), d.qpos[self.body.qpos].copy()))
        if i % CHECK_EVERY == 0 or i == self.n_steps:
            mujoco.mj_kinematics(m, d)  # mj_step leaves the kinematics of the state before its integration
            position, orientation = tuple(d.qpos[0:3].tolist()), _xyzw(d.qpos[3:7])
            reset = bool(self._warnings[_BAD].any())  # MuJoCo resets a blown-up state; that is a divergence
            if self.sample(i, position, orientation, d.qvel[self.body.dofs], reset):
                return True
        self.ended = self.ended or i == self.n_steps
        return self.ended


class MujocoSenses(Senses):
    """The senses of a :class:`MujocoBody`: the same quantities, ranges and filter as PyBullet's;
    a contact sphere's force is the normal force MuJoCo's solver found for its contacts."""

    def __init__(self, body: MujocoBody) -> None:
        super().__init__(body)
        m = body.model
        self._contact_of = body.contact_of_geom  # geom id -> contact point index (-1: the ground, a bump)
        if m.opt.cone != mujoco.mjtCone.mjCONE_PYRAMIDAL:
            raise ValueError("MujocoSenses reads normal forces off pyramidal friction cones")

    def _measure(self, raw: np.ndarray, first: bool) -> None:
        body = self.body
        m, d = body.model, body.data
        mujoco.mj_kinematics(m, d)  # the state mj_step left, not the one it started from
        rotation = d.xmat[body.root].reshape(3, 3)
        raw[0] = body._mass_share @ d.xipos[body.bodies, 2]
        raw[1:4] = rotation.T @ d.qvel[0:3]
        raw[4:7] = d.qvel[3:6]  # the free joint's angular velocity is in the root's frame already
        raw[7:10] = rotation[2]
        n = self.n_contacts
        if first or not d.ncon:
            raw[10 : 10 + n] = 0.0
            return
        contacts = d.contact  # one side of each is a sphere, the other the ground
        _contact_forces(contacts.geom, contacts.efc_address, d.efc_force, self._contact_of, raw[10 : 10 + n])
