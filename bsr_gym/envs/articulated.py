"""Cujo, Rex and Bob the Biped with BSR controllers."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from gymnasium.utils import EzPickle

from bsr_gym.characters import ArticulatedSpec, UrdfSpec, load_character
from bsr_gym.controllers.foot_placement import FootPlacementGenome
from bsr_gym.controllers.kinds import CONTROLLERS, PAPER_STEPS
from bsr_gym.controllers.sensor_bsr import SensorBSRGenome
from bsr_gym.engines import HAS_PYBULLET, MissingEngine, default_backend, require_pybullet, say_fallback
from bsr_gym.envs.base import BSREnv, padded
from bsr_gym.envs.options import (ArticulatedOptions, ControllerOptions, EngineOptions, EpisodeOptions, OutputOptions,
                                  ScoringOptions)
from bsr_gym.registry import Registry
from bsr_gym.scenarios import Ground, Scenario
from bsr_gym.render import Camera, steps_per_frame
from bsr_gym.sim.articulated import ArticulatedBody, FigureState
from bsr_gym.sim.urdf import UrdfBody
from bsr_gym.sim.pushes import push_schedule
from bsr_gym.sim.senses import Senses
from bsr_gym.sim.world import PhysicsConfig, World
from bsr_gym.tasks import make_task
from bsr_gym.tasks.articulated import headings

# spec class -> the body that simulates it (PyBullet)
BODIES = {ArticulatedSpec: ArticulatedBody, UrdfSpec: UrdfBody}


def _mujoco() -> tuple[type, dict[type, type]]:
    try:
        from bsr_gym.sim.mujoco_body import MujocoBody, MujocoWorld  # imported only when asked for
        from bsr_gym.sim.mujoco_urdf import MujocoUrdfBody
    except ImportError as error:
        raise MissingEngine(f"backend='mujoco' needs MuJoCo ({error}): pip install 'bsr-gym[mujoco]'") from None
    return MujocoWorld, {ArticulatedSpec: MujocoBody, UrdfSpec: MujocoUrdfBody}


# backend -> (the spec classes it simulates, a loader of (its world, spec class -> body)); docs/backends.md
ENGINES = Registry("backend", {"pybullet": ((ArticulatedSpec, UrdfSpec), lambda: (World, BODIES)),
                               "mujoco": ((ArticulatedSpec, UrdfSpec), _mujoco)},
                   note=" (backend='numba' simulates the mass-spring lattices only)")


_SUMMARY_EVERY = 2  # recorded samples (every 10 steps) between centre-of-mass path entries in info
_CHECK_EVERY = 10  # physics steps between the motion's samples (bsr_gym.sim.articulated)


@dataclass
class _Stage:
    """A world with one ground, the figure built in it, and its senses (for the sensor controller)."""

    world: World
    body: ArticulatedBody
    senses: Senses | None
    camera: Camera | None = None


class ArticulatedEnv(BSREnv, EzPickle):
    """An articulated figure (rods with two-angle joints, or a URDF robot) learns to bound, walk or turn.

    ## Description
    The seed paper's 3D articulated figures (§2): rods joined by joints with two Euler angles
    (theta, psi), standing on point feet, simulated by PyBullet (or MuJoCo: ``backend``) at a
    fixed time step. PD torques, limited to plausible maxima, make the joints follow the angles
    the controller commands. One step of this env simulates the whole motion (1000 physics steps
    by default).

    ## Action Space
    ``Box(-1, 1, (D,), float32)``: the whole controller. For the time-based BSR controller
    (``controller="time"``, paper §2.1) with C = 4 rules, D = 2CN - 1 (87 for Rex, Cujo and
    Bob, all N = 11 rods): per rule the time it takes over (rule 0 at 0), 2(N-1) target
    angles within the joint limits and a log-scaled time constant in [0.02, 1] s; the period is
    T/5. For the sensor BSR controller (``controller="sensor"``, §2.2; Bob's default) with 10
    rules: per rule a low and a high bound for every normalized sense and the joint targets,
    D = 10 x (2S + 20): 880 for Bob (S = 34), 1280 for Rex (S = 54), 1240 for Cujo (S = 52).
    For Bob's foot-placement walker (``controller="foot-placement"``), D = 12 gains.
    Every point decodes to a valid controller; entries outside [-1, 1] are clipped.

    ## Observation Space
    ``Box(0, 1, (1,), float32)``, always zero.

    ## Rewards
    See :mod:`bsr_gym.tasks.articulated`; distances in metres of the centre of mass, relative to
    the heading at the start of the scored segment:
    - ``bound`` (Cujo): forward distance.
    - ``walk`` (Rex): forward - 0.5 x sideways - 1 x fell.
    - ``turn`` (Rex): 1 - |turn - 90 deg| / 90 deg - 1 x fell.
    - ``biped_walk`` (Bob): forward - 0.5 x |net turn in rad| - 1 x fell + 0.5 x seconds before a fall.
    A fall (root tilted past 60 degrees, or below its fall height) ends the simulation early.
    A diverged simulation (joint speeds over 95 rad/s, PyBullet clamping joints at 100, or NaN) scores -10 with
    ``info["diverged"] = True``.

    ## Starting State
    The rest pose, at rest, feet on the ground; or, with ``prelude=[v1, v2, ...]``, the exact
    state where those controllers, run one after another from the rest pose, left the figure.
    Only the new segment is scored.

    ## Episode End
    Every step terminates (``terminated=True``, ``truncated=False``); ``step`` may be called
    again without ``reset``.

    ## Info
    The fitness terms (``forward``, ``sideways``, ``turn_deg``, ``min_up``, ``fell``, ``seconds``),
    ``diverged``, ``steps`` and ``com_path`` (the centre of mass every 20 steps). With the sensor
    controller also ``rules_fired`` (indices of the rules chosen at least once) and, with
    ``record_senses=True``, ``senses``: the filtered normalized senses as the controller read them,
    every 10 steps, (n, S).

    ## Rendering
    ``gui=True`` simulates in PyBullet's window in real time instead (needs a display).
    ``render_mode="rgb_array"`` (the last frame) or ``"rgb_array_list"`` (every frame of the last
    motion at 30 fps): PyBullet's CPU renderer, headless, a camera following the root rod.

    ## Arguments
    Every keyword but ``character`` and ``task`` belongs to one typed group of :mod:`bsr_gym.envs.options`
    (which checks it; the env keeps them as ``env.options``): ``ControllerOptions`` (``controller``, ``n_rules``,
    ``t_per``), ``EpisodeOptions`` (``n_steps``, ``horizon``, ``prelude``, ``scenarios``), ``ScoringOptions``
    (``task_options``, ``aggregate``), ``EngineOptions`` (``backend``, ``threads``, ``physics``) and
    ``OutputOptions`` (``render_mode``, ``gui``, ``record_senses``, ``record_poses``).

    ``character``: a shipped figure ("cujo", "rex", "bob", "unitree_a1", "laikago", "mini_cheetah"), the
    path of a character file, its parsed JSON or a spec (docs/characters.md): rods with two-angle
    joints, or a URDF robot whose revolute joints become the controller's angles (position motors);
    ``task`` ("bound", "walk", "turn", "biped_walk"),
    ``controller`` ("time", "time-symmetric", "sensor", "sensor-affine": sensor rules whose targets move with the
    senses, :mod:`bsr_gym.controllers.sensor_affine`; "foot-placement": Bob's state-feedback reference walker, 12
    gains, :mod:`bsr_gym.controllers.foot_placement`), ``n_rules`` (4 time-based, 10 sensor), ``t_per`` (s; time-based
    only, default T/5), ``n_steps`` (1000), ``record_senses`` (False), ``record_poses`` (0: physics steps
    between poses kept in ``env.last_trajectory.poses`` for analysis, :mod:`bsr_gym.metrics`),
    ``physics`` (:class:`PhysicsConfig`, time step 1/240 s), ``prelude`` (controller vectors),
    ``task_options`` (keyword overrides of the task's weights, e.g. ``{"step_bonus": 0.0}`` for
    Bob; the names are those of :class:`bsr_gym.tasks.articulated.Locomotion` or ``Turn``),
    ``backend`` ("pybullet", the default where it is installed and the reference; or "mujoco", the
    default without PyBullet, the rod figures only: the same character as an MJCF model,
    docs/backends.md); ``threads`` (1: MuJoCo's rollout threads
    for :meth:`step_batch` of time-based controllers).

    ## Version History
    - v0: initial release.
    """

    controller_kinds = tuple(CONTROLLERS)

    def __init__(
        self,
        character: str = "rex",
        task: str = "walk",
        controller: str = ControllerOptions.controller,
        n_rules: int | None = ControllerOptions.n_rules,
        t_per: float | None = ControllerOptions.t_per,
        n_steps: int | None = EpisodeOptions.n_steps,
        physics: PhysicsConfig = PhysicsConfig(),
        prelude: Sequence[Any] = EpisodeOptions.prelude,
        render_mode: str | None = OutputOptions.render_mode,
        gui: bool = OutputOptions.gui,
        record_senses: bool = OutputOptions.record_senses,
        record_poses: int = OutputOptions.record_poses,
        task_options: dict[str, Any] | None = ScoringOptions.task_options,
        horizon: float | None = EpisodeOptions.horizon,
        scenarios: Sequence[Scenario | dict] | None = EpisodeOptions.scenarios,
        aggregate: str | float = ScoringOptions.aggregate,
        backend: str | None = EngineOptions.backend,
        threads: int = EngineOptions.threads,
    ) -> None:
        # pickled and copied as Gymnasium's envs are: rebuilt from these arguments, a PyBullet client of its own
        EzPickle.__init__(self, character, task, controller, n_rules, t_per, n_steps, physics, prelude, render_mode, gui,
                          record_senses, record_poses, task_options, horizon, scenarios, aggregate, backend, threads)
        # the keywords in their groups, each checked as it is made (bsr_gym.envs.options)
        self.options = options = ArticulatedOptions.of(
            controller=controller, n_rules=n_rules, t_per=t_per, n_steps=n_steps, horizon=horizon, prelude=prelude,
            scenarios=scenarios, task_options=task_options, aggregate=aggregate, backend=backend, threads=threads,
            physics=physics, render_mode=render_mode, gui=gui, record_senses=record_senses, record_poses=record_poses)
        engine, episode, output, controller = options.engine, options.episode, options.output, options.controller.controller
        defaulted, backend = engine.backend is None, default_backend("articulated") if engine.backend is None else engine.backend
        ENGINES.lookup(backend)
        self.backend, self.threads, self._rollouts = backend, engine.threads, None
        CONTROLLERS.lookup(controller)
        self.character = load_character(character, kinds=tuple(BODIES))
        kind = type(self.character)
        if kind not in ENGINES[backend][0]:
            raise ValueError(f"{self.character.name} ({kind.__name__}) runs on "
                             f"{', '.join(b for b, (kinds, _) in ENGINES.items() if kind in kinds)} only, "
                             f"not on backend={backend!r}")
        if backend == "pybullet":  # its world is built at first use: say now what it needs
            require_pybullet("a PyBullet world")
        self._world_class, self._bodies = ENGINES[backend][1]()
        self.n_steps = episode.steps(physics.time_step, PAPER_STEPS)
        genome = CONTROLLERS[controller](self.character, options.controller.n_rules, options.controller.t_per,
                                         physics.time_step)
        super().__init__(genome, output.render_mode, episode.scenarios, options.scoring.aggregate)
        self.env_name = f"{self.character.name}[{task}, {controller}]"
        self.task = make_task(task, options.scoring.task_options)  # an unknown task: a ValueError naming the valid ones
        if self.task.needs_feet and not self.character.foot_indices:
            raise ValueError(f"task {task!r} counts footfalls and {self.character.name} has no feet; mark them in the "
                             "character file ('feet' of a rod or a URDF robot), or pass task_options={'step_bonus': 0.0}")
        self.controller_kind, self.record_senses, self.record_poses = controller, output.record_senses, output.record_poses
        self.physics, self._gui = physics, output.gui
        self._stages: dict[Ground, _Stage] = {}
        self._painters: dict[Ground, _Stage] = {}  # PyBullet worlds that draw another engine's motions
        self._plays: list[tuple[_Stage, Any]] = []  # (stage, trajectory) of each play of the last evaluation
        self._start_state: FigureState | None = None  # the flat world is built when first used (bsr-gym list builds none)
        for index, vector in enumerate(episode.prelude):
            trajectory = self.play(self.validate(vector), None, stop_on_fall=False)
            if trajectory.diverged:
                raise ValueError(f"{self.env_name}: prelude controller {index} diverged")
            self._start_state = trajectory.final
        if output.gui:  # a window opens when the env is made, as it was asked for (and an engine without one says so now)
            self._stage(Ground())
        if defaulted:
            say_fallback("articulated")

    @property
    def world(self):
        """The simulator's world on flat ground (made at first use)."""
        return self._stage(Ground()).world

    @property
    def body(self):
        """The figure in the flat world."""
        return self._stage(Ground()).body

    @property
    def senses(self):
        """The sensor controller's senses of the figure in the flat world (None for other controllers)."""
        return self._stage(Ground()).senses

    @property
    def start_state(self) -> FigureState:
        """Where every play starts: the rest pose, or where the prelude left the figure."""
        if self._start_state is None:
            self._start_state = self.body.rest
        return self._start_state

    @start_state.setter
    def start_state(self, state: FigureState) -> None:
        self._start_state = state

    def _stage(self, ground: Ground) -> _Stage:
        """The world of this ground (made once; each ground has its own PyBullet client)."""
        if ground not in self._stages:
            world = self._world_class(self.physics, gui=self._gui and ground.flat, ground=ground,
                                      visuals=self.render_mode is not None)
            body = self._bodies[type(self.character)](world, self.character)
            sensed = isinstance(self.genome, SensorBSRGenome)  # the sensor controllers read the figure's senses
            self._stages[ground] = _Stage(world, body, body.senses() if sensed else None)
        return self._stages[ground]

    def _start(self, scenario: Scenario | None) -> FigureState:
        """The start state of a play: the env's own, with a scenario's start push instead of the
        character's (from the rest pose) or added to the velocity a prelude left (after one)."""
        state = self.start_state
        push = None if scenario is None else scenario.start_velocity(float(headings(np.array([state.base_orientation]))[0]))
        if push is None:
            return state
        linear = push if state is self.body.rest else np.add(state.base_linear, push)
        return dataclasses.replace(state, base_linear=tuple(float(v) for v in linear))

    def play(self, vector: np.ndarray, scenario: Scenario | None, timed: bool = False, stop_on_fall: bool = True):
        controller = self.genome.decode(vector)
        if isinstance(self.genome, FootPlacementGenome):  # state feedback: a closed loop over the body, as play_policy's
            walker = controller.policy(self.character.angle_names, self.start_state.command, self.world.config.time_step)
            return self.play_policy(walker, scenario, stop_on_fall, timed)

        def drive(stage: _Stage, start: FigureState, n_steps: int, dt: float, common: dict):
            if stage.senses is None:
                self.policy = None
                return stage.body.simulate(controller.angle_commands(n_steps, dt, start.command), start, **common)
            self.policy = controller.policy(stage.senses, start.command, dt, record=self.record_senses)
            return stage.body.simulate(None, start, policy=self.policy, n_steps=n_steps, **common)

        return self._play(drive, scenario, timed, stop_on_fall)

    def play_policy(self, policy, scenario: Scenario | None = None, stop_on_fall: bool = True, timed: bool = False):
        """Play any closed-loop controller on this env's figure, start, ground and pushes (a
        scenario's, or the env's own): ``policy(i, q, body)`` returns the joint targets (rad) for
        physics step ``i`` from the joint angles ``q``, and may read ``body`` (an
        :class:`ArticulatedBody`: its ``id``, ``foot_positions()``, ``center_of_mass()``). Returns the
        trajectory; ``env.task.score(trajectory)`` is its fitness on this env's task."""
        def drive(stage: _Stage, start: FigureState, n_steps: int, dt: float, common: dict):
            self.policy = None
            return stage.body.simulate(None, start, policy=lambda i, angles: policy(i, angles(), stage.body),
                                       n_steps=n_steps, **common)

        return self._play(drive, scenario, timed, stop_on_fall)

    def _play(self, drive, scenario: Scenario | None, timed: bool, stop_on_fall: bool):
        """One motion under a scenario: its ground's stage, start, horizon and pushes around ``drive``."""
        stage = self._stage(Ground() if scenario is None else scenario.ground)
        dt = self.world.config.time_step
        n_steps = self.n_steps if scenario is None else scenario.n_steps(self.n_steps, dt)
        record = steps_per_frame(dt, self.metadata["render_fps"]) if self.render_mode else self.record_poses
        kicks = push_schedule(stage.body, scenario.pushes, dt) if scenario is not None and scenario.pushes else None
        common = dict(stop_on_fall=stop_on_fall, timed=timed, record_every=record, track_feet=self.task.needs_feet,
                      kicks=kicks)
        self._play_steps = n_steps
        trajectory = drive(stage, self._start(scenario), n_steps, dt, common)
        self._plays.append((stage, trajectory))
        return trajectory

    def summary(self) -> dict[str, Any]:
        trajectory, n_steps = self.last_trajectory, self._play_steps
        info = {"steps": trajectory.steps,
                "com_path": padded(trajectory.com[::_SUMMARY_EVERY], n_steps // (_CHECK_EVERY * _SUMMARY_EVERY) + 1
                                   ).astype(np.float32)}
        if self.policy is not None:
            info["rules_fired"] = self.policy.fired.copy()
            if self.record_senses:  # float64: exact points for the relevance heuristic
                recorded = np.array(self.policy.recorded).reshape(-1, self.genome.n_senses)
                info["senses"] = padded(recorded, -(-n_steps // self.policy.record_every))
                info["senses_recorded"] = len(recorded)
        return info

    def evaluate(self, vector: np.ndarray, timed: bool = False) -> tuple[float, dict[str, Any]]:
        self._plays = []
        return super().evaluate(vector, timed)

    def evaluate_batch(self, vectors: np.ndarray) -> list[tuple[float, dict[str, Any]]]:
        """On MuJoCo, a batch of time-based controllers (their commands known in advance) without
        scenarios, drawing or recorded poses runs through ``mujoco.rollout`` in ``threads`` threads
        (:class:`bsr_gym.sim.mujoco_rollouts.Rollouts`): each result is the one :meth:`step` gives."""
        batched = (self.backend == "mujoco" and not isinstance(self.genome, SensorBSRGenome) and self.scenarios is None
                   and self.render_mode is None and not self.record_poses)
        if not batched:
            return super().evaluate_batch(vectors)
        if self._rollouts is None:
            from bsr_gym.sim.mujoco_rollouts import Rollouts

            self._rollouts = Rollouts(self.body, self.threads)
        start, dt = self.start_state, self.world.config.time_step
        commands = np.stack([self.genome.decode(v).angle_commands(self.n_steps, dt, start.command) for v in vectors])
        flat = self._stage(Ground())
        results = []
        for trajectory in self._rollouts.run(commands, start, track_feet=self.task.needs_feet):
            self.policy, self._play_steps, self._plays = None, self.n_steps, [(flat, trajectory)]
            self.last_trajectory = trajectory  # what summary() reads
            results.append(self.score(trajectory, **self.summary()))
        return results

    def motion_frames(self) -> list[np.ndarray]:
        return [self._frame(*pose, stage=stage) for stage, trajectory in self._plays for pose in trajectory.poses]

    def start_frame(self) -> np.ndarray:
        s = self.start_state
        return self._frame(s.base_position, s.base_orientation, s.angles)

    def _frame(self, position, orientation, angles, live: bool = False, stage: _Stage | None = None) -> np.ndarray:
        """A frame of the figure in this pose; ``live=True``: it is in that pose now, mid-motion
        (a per-step env), so nothing is moved."""
        stage = stage or self._stage(Ground())
        if not isinstance(stage.world, World):  # another engine's motion: PyBullet draws it in that pose, as any figure
            if not HAS_PYBULLET:
                return stage.body.frame(position, orientation, angles, live)
            stage, live = self._painter(stage.world.terrain), False
        if not stage.body.drawable:
            raise RuntimeError(f"{self.env_name} was made without render_mode, so without its meshes; make it with "
                               "render_mode='rgb_array' (or 'rgb_array_list') to draw frames")
        if stage.camera is None:
            stage.camera = Camera(stage.world.client, distance=4.0 * stage.body.start_position[2] + 1.0,
                                  ground=None if stage.world.gui else stage.world.ground)
        if not live:
            stage.body.show_pose(position, orientation, angles)
        return stage.camera.frame((position[0], position[1], stage.body.start_position[2] * 0.6))

    def drawn_figure(self, ground: Ground = Ground()):
        """The PyBullet figure that shows this env's poses on ``ground``: its own body on PyBullet, or
        on another engine a PyBullet figure of the same character put in each pose it recorded (the
        3D viewer reads shapes, link frames and soles off it). Needs PyBullet."""
        if self.backend == "pybullet":
            return self._stage(ground).body
        return self._painter(ground).body

    def _painter(self, ground: Ground) -> _Stage:
        """A PyBullet stage that only draws (the mujoco backend's frames): the same figure on the same
        ground, put in each pose the motion recorded."""
        if ground not in self._painters:
            world = World(self.physics, ground=ground, visuals=True)
            self._painters[ground] = _Stage(world, BODIES[type(self.character)](world, self.character), None)
        return self._painters[ground]

    def close(self) -> None:
        for stage in [*self._stages.values(), *self._painters.values()]:
            stage.world.close()
        super().close()

