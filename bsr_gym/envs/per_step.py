"""Per-step control twins of the one-step envs: the Gymnasium locomotion shape, same fitness.

Each twin wraps its one-step env (same character, world, task and starting state) and drives
the same motion object (:class:`ArticulatedMotion`, :class:`MassSpringMotion`), so a motion is
the same motion whichever env runs it. The reward of a step is the increase of the task's
fitness of the motion so far; every task's fitness of a motion that has not started is 0, so
the undiscounted return of an episode telescopes to the one-step env's fitness of that motion.
"""
from __future__ import annotations

import functools
import math
import numbers
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.utils import EzPickle

from bsr_gym.controllers.genome import from_unit, to_unit
from bsr_gym.envs.articulated import ArticulatedEnv
from bsr_gym.envs.base import BSREnv, validate_vector
from bsr_gym.envs.mr_jello import MrJelloEnv
from bsr_gym.scenarios import Ground, Scenario, as_scenario, as_scenarios
from bsr_gym.sim.articulated import ArticulatedMotion
from bsr_gym.sim.kabsch_numba import CompiledKinematics
from bsr_gym.sim.mass_spring import MassSpringMotion
from bsr_gym.sim.pushes import push_schedule
from bsr_gym.sim.senses import MassSpringSenses, sense_count

DEFAULT_FRAME_SKIP = 5  # physics steps per control step: 48 Hz at 240 Hz, the sensor controller's rate


class PerStepEnv(gym.Env):
    """Base of the twins: one control step = ``frame_skip`` physics steps under one action.

    Subclasses build ``self.motion_env`` (the one-step env), the spaces, and implement
    :meth:`_start`, :meth:`_advance`, :meth:`_observe`, :meth:`_trajectory` and :meth:`_frame`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 48}

    def __init__(self, motion_env: BSREnv, frame_skip: int, render_mode: str | None, normalize_actions: bool,
                 command_tau: float | None = None, scenarios: Sequence[Scenario | dict] | None = None) -> None:
        if int(frame_skip) < 1:
            raise ValueError(f"frame_skip must be a positive integer (physics steps per action), got {frame_skip}")
        if command_tau is not None and (isinstance(command_tau, bool) or not isinstance(command_tau, numbers.Real)
                                        or not 0 < command_tau < np.inf):
            raise ValueError(f"command_tau must be a positive number of seconds (the commands' lag behind the "
                             f"actions) or None (no lag), got {command_tau!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.motion_env, self.frame_skip, self.render_mode = motion_env, int(frame_skip), render_mode
        self.task, self.n_steps = motion_env.task, motion_env.n_steps
        self.control_rate = 1.0 / (self.frame_skip * motion_env.physics.time_step)
        self.metadata = {**self.metadata, "render_fps": round(self.control_rate)}
        self.motion = None
        self.normalize_actions = bool(normalize_actions)
        # the BSR controllers' first-order lag, if asked: each physics step the command moves this
        # share of the way to the action's target (None: the target is commanded at once)
        self.command_tau = None if command_tau is None else float(command_tau)
        self._lag = None if command_tau is None else -math.expm1(-motion_env.physics.time_step / self.command_tau)
        self.timed = False  # benchmarks: accumulate stepSimulation time in motion_env.world.step_seconds
        # training under disturbances: each reset draws one of these (self.np_random), unless told one
        self.scenarios = None if scenarios is None else as_scenarios(scenarios)

    def _spaces(self, low: np.ndarray, high: np.ndarray, n_senses: int) -> None:
        """Actions in [-1, 1] mapped onto [low, high], or (``normalize_actions=False``) in those units."""
        self.low, self.high = low, high
        bounds = (-1.0, 1.0) if self.normalize_actions else (low, high)
        self.action_space = gym.spaces.Box(*bounds, (len(low),), np.float64 if not self.normalize_actions else np.float32)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (n_senses,), np.float32)

    def _command(self, action: np.ndarray) -> np.ndarray:
        return from_unit(action, self.low, self.high) if self.normalize_actions else action

    def hold_action(self) -> np.ndarray:
        """The action that commands the start posture (a policy's zero point)."""
        command = np.asarray(self._start_command(), float)
        return to_unit(command, self.low, self.high) if self.normalize_actions else command

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Back to the starting state (deterministic: ``seed`` only seeds ``self.np_random``), or, with
        ``options={"scenario": Scenario or its dict}``, to a scenario's: its ground, start push,
        horizon and pushes (docs/envs.md; articulated figures). A twin made with ``scenarios=[...]``
        draws one of them with ``self.np_random`` at each reset that names none."""
        super().reset(seed=seed)
        unknown = set(options or {}) - {"scenario"}
        if unknown:
            raise ValueError(f"{self._name()}: unknown reset options {sorted(unknown)}; the twins take "
                             "options={'scenario': Scenario or its dict}")
        scenario = (options or {}).get("scenario")
        if scenario is not None:
            scenario = as_scenario(scenario, "options['scenario']")
        elif self.scenarios is not None:
            scenario = self.scenarios[self.np_random.integers(len(self.scenarios))]
        self.motion = self._start(scenario)
        self._commanded = np.array(self._start_command(), float)  # where the lag starts
        self.fitness, self._scored_samples = 0.0, 1
        self._running = self.task.running()  # the task's score kept up a sample at a time, if it has one
        info = {"fitness": 0.0, "steps": 0}
        if scenario is not None:
            info["scenario"] = scenario.name
        return self._observe(), info

    def step(self, action):
        if self.motion is None or self.motion.ended:
            raise RuntimeError(f"{self._name()}: the episode has ended (or never began); call reset() first")
        target = self._target(action)
        for _ in range(self.frame_skip):
            self._commanded = self._followed(target, self._commanded)
            if self._advance(self._commanded):
                break
        motion, info = self.motion, {}
        if self._samples() > self._scored_samples or motion.ended:  # the fitness changes only with new samples
            fitness, info = (self.task.diverged_fitness, {}) if motion.diverged else self._score()
            self._scored_samples = self._samples()
        else:
            fitness = self.fitness
        reward, self.fitness = float(fitness) - self.fitness, float(fitness)
        terminated = bool(motion.diverged or motion.fell)
        truncated = bool(motion.ended and not terminated)
        info.update(fitness=self.fitness, steps=motion.steps, diverged=motion.diverged)
        return self._observe(), reward, terminated, truncated, info

    def physics_commands(self, actions: Sequence[np.ndarray]) -> np.ndarray:
        """The command of every physics step an episode of ``actions`` gives: each action held for
        ``frame_skip`` steps, through the command lag if the twin has one. (steps, A), in radians (metres)."""
        commanded, commands = np.array(self._start_command(), float), []
        for action in actions:
            target = self._target(action)
            for _ in range(self.frame_skip):
                commanded = self._followed(target, commanded)
                commands.append(commanded)
        return np.array(commands, float).reshape(-1, self.action_space.shape[0])

    def _target(self, action) -> np.ndarray:
        """An action, checked, as the command it asks for (radians or metres)."""
        space = self.action_space
        return self._command(validate_vector(action, space.shape[0], self._name(), space.low, space.high))

    def _followed(self, target: np.ndarray, commanded: np.ndarray) -> np.ndarray:
        """The command of the next physics step: the target itself, or, through the lag, ``commanded``
        moved 1 - exp(-dt / tau) of the way to it (a new array: the motion keeps the one it was given)."""
        return target if self._lag is None else commanded + self._lag * (target - commanded)

    def one_step_fitness(self, actions: Sequence[np.ndarray]) -> tuple[float, dict]:
        """The one-step env's (fitness, terms) of the motion an episode of ``actions`` makes from the
        nominal start, simulated by the one-step env's own body: the same motion, so the fitness is
        the episode's return (tested). Scenarios are not replayed."""
        one_step = self.motion_env
        commands = self.physics_commands(actions)
        start = getattr(one_step, "start_state", None)
        trajectory = one_step.body.simulate(commands) if start is None else one_step.body.simulate(commands, start)
        return one_step.score(trajectory)

    def _score(self) -> tuple[float, dict]:
        if self._running is not None:
            return self._running.score(self.motion)
        return self.task.score(self._trajectory())

    def render(self):
        """``rgb_array``: the figure as it is now."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        return self._frame()

    def close(self) -> None:
        self.motion_env.close()
        super().close()

    def _name(self) -> str:
        return self.spec.id if self.spec is not None else type(self).__name__

    def _samples(self) -> int:
        return self.motion.steps + 1


class ArticulatedControlEnv(PerStepEnv, EzPickle):
    """Per-step twin of :class:`ArticulatedEnv`: a policy sets a figure's joint targets (Cujo, Rex, Bob, a robot).

    ## Description
    The same figure, task and physics as the one-step env (``BSR/RexWalk-v0`` for
    ``BSR/RexWalkControl-v0``), controlled the way Gymnasium's locomotion envs are: every control
    step the agent observes the figure's senses and sets the target angles its PD joints track.

    ## Action Space
    ``Box(-1, 1, (A,), float32)``: one target per joint angle, mapped linearly onto the joint
    limits (A = 2(N-1) = 20 for the rod figures, 12 for the URDF quadrupeds). The targets hold for ``frame_skip`` physics steps (5:
    48 Hz, the sensor controller's rate). With ``command_tau`` (s) the PD joints track commands that
    follow the targets with a first-order lag, as the BSR controllers' do (the sensor BSR's is
    0.05 s); by default they track the targets at once. Non-finite entries or a wrong shape raise
    ``ValueError``.

    ## Observation Space
    ``Box(-1, 1, (S,), float32)``: the sensor BSR controller's senses (:mod:`bsr_gym.sim.senses`),
    low-pass filtered and normalized, read every control step: S = 34 Bob, 54 Rex, 52 Cujo, 30 a
    URDF quadruped (its four feet are its contact points).

    ## Rewards
    The increase, over the step, of the one-step env's fitness of the motion so far (computed
    on the samples taken every 10 physics steps, so every second step at 48 Hz). The episode's
    undiscounted return equals the one-step env's fitness for the same motion (tested to 1e-6).

    ## Starting State
    As the one-step env: the rest pose, or where ``prelude`` controllers left the figure.
    ``reset(options={"scenario": s})`` (a :class:`bsr_gym.scenarios.Scenario` or its dict) plays
    the episode as the one-step env plays that scenario: on its ground, from its start push, to its
    horizon, under its pushes (how ``bsr-gym robustness`` tests a neural policy). A twin made with
    ``scenarios=[...]`` draws one of them at each reset that names none (``self.np_random``, so a
    seed gives the same draws): an agent trains under disturbances (``info["scenario"]``: its name).

    ## Episode End
    ``terminated`` when the figure falls (root tilted past 60 degrees or below its fall height,
    checked every 10 physics steps, as in the one-step env) or the simulation diverges (joint
    speeds over 95 rad/s: the reward then brings the return to the task's divergence fitness,
    -10); ``truncated`` after ``n_steps`` physics steps (1000: 200 control steps), or a scenario's horizon.

    ## Info
    ``fitness`` (so far), ``steps`` (physics steps so far), ``diverged``, and on steps that took a
    sample the task's terms (``forward``, ``sideways``, ``turn_deg``, ``min_up``, ``fell``, ``seconds``).

    ## Arguments
    ``character``, ``task``, ``n_steps``, ``physics``, ``prelude`` and ``controller`` (the kind of the
    prelude's vectors) as :class:`ArticulatedEnv`; ``frame_skip`` (5); ``command_tau`` (None: no lag);
    ``scenarios`` (None: every episode the one-step env's own; no ``aggregate``: an episode plays
    one); ``render_mode`` ("rgb_array").

    ## Version History
    - v1: ``command_tau=0.05`` by default: the commands follow the actions through the BSR
      controllers' own 50 ms lag, so an agent's first random actions do not throw the figure about
      (SB3's PPO with its defaults for 30,000 steps on Rex's v0: 3,913 of 3,957 episodes diverged,
      7.8 steps long on average; on v1 none of 221; ``python benchmarks/twin_versions.py``).
    - v0: initial release; the commands are the actions at once unless ``command_tau`` is given.
    """

    def __init__(self, character: str = "rex", task: str = "walk", controller: str = "time", frame_skip: int = DEFAULT_FRAME_SKIP,
                 normalize_actions: bool = True, render_mode: str | None = None, command_tau: float | None = None,
                 scenarios: Sequence[Scenario | dict] | None = None, **one_step: Any) -> None:
        EzPickle.__init__(self, character, task, controller, frame_skip, normalize_actions, render_mode, command_tau,
                          scenarios, **one_step)
        if "aggregate" in one_step:  # the one-step env's would be taken and never used
            raise ValueError(f"a twin's episode plays one scenario, so it takes no aggregate (got "
                             f"{one_step['aggregate']!r}); a policy-search env (BSR/<Env>Policy-v0) aggregates "
                             "an evaluation's scenarios")
        env = ArticulatedEnv(character, task, controller, render_mode=render_mode, **one_step)  # its meshes, if drawn
        super().__init__(env, frame_skip, render_mode, normalize_actions, command_tau, scenarios)
        self._senses = {}  # each ground's, made when first used (bsr-gym list makes none)
        limits = env.character.angle_limits
        self._spaces(limits[:, 0], limits[:, 1], sense_count(env.character))

    def _start_command(self) -> np.ndarray:
        return self.motion_env.start_state.command

    # the world and body, and the senses, of the episode's ground: the flat ground's until a reset
    # sets them (plain attributes from then on: the control steps read them)
    @functools.cached_property
    def stage(self):
        return self.motion_env._stage(Ground())

    @functools.cached_property
    def senses(self):
        return self._senses_on(Ground())

    def _senses_on(self, ground: Ground):
        """The senses of the figure on ``ground`` (each ground's body has its own), made once."""
        if ground not in self._senses:
            senses = self._senses[ground] = self.motion_env._stage(ground).body.senses()
            senses.set_period(self.frame_skip * self.motion_env.physics.time_step)
        return self._senses[ground]

    def _start(self, scenario: Scenario | None) -> ArticulatedMotion:
        """A motion as the one-step env plays one: on the scenario's ground (its own world and
        body), from its start push, to its horizon, under its pushes."""
        env = self.motion_env
        dt = env.world.config.time_step
        ground = Ground() if scenario is None else scenario.ground
        self.stage = stage = env._stage(ground)
        self.senses = self._senses_on(ground)
        self.senses.reset()
        n_steps = self.n_steps if scenario is None else scenario.n_steps(self.n_steps, dt)
        kicks = push_schedule(stage.body, scenario.pushes, dt) if scenario is not None and scenario.pushes else None
        return stage.body.motion(env._start(scenario), n_steps, timed=self.timed,
                                 record_every=env.record_poses,  # analysis (metrics)
                                 track_feet=env.task.needs_feet, kicks=kicks)

    def _advance(self, target: np.ndarray) -> bool:
        return self.motion.advance(target)  # on the joints the observation read, if nothing has stepped since

    def _samples(self) -> int:
        return len(self.motion.samples)

    def _trajectory(self):
        return self.motion.trajectory(with_final=False)

    def _observe(self) -> np.ndarray:
        senses = self.senses.read(self.motion.angles())  # clipped, so only a blown-up state gives NaN
        return (senses if np.isfinite(senses).all() else np.nan_to_num(senses)).astype(np.float32)

    def _frame(self) -> np.ndarray:
        state = self.stage.body.get_state(self.motion.target)
        return self.motion_env._frame(state.base_position, state.base_orientation, state.angles, live=True,
                                      stage=self.stage)


class MrJelloControlEnv(PerStepEnv, EzPickle):
    """Per-step twin of :class:`MrJelloEnv`: a policy sets Mr. Jello's 24 spring rest lengths.

    ## Description
    The same cube, task and physics as the one-step env (``BSR/MrJelloJump-v0`` for
    ``BSR/MrJelloJumpControl-v0``); every control step the agent observes his state and sets the
    rest lengths of his springs.

    ## Action Space
    ``Box(-1, 1, (24,), float32)``: each spring's rest length, mapped onto natural x (1 +- 0.2) as
    in the BSR controller, held for ``frame_skip`` physics steps (5: 48 Hz). The BSR controller's
    lag is the controller's, not the body's: an agent may change a rest length at once, or, with
    ``command_tau`` (s), have the rest lengths follow its actions with that first-order lag.

    ## Observation Space
    ``Box(-1, 1, (63,), float32)``: :class:`bsr_gym.sim.senses.MassSpringSenses` (centre of mass
    height and velocity, up axis, mass positions and velocities relative to the centre of mass,
    ground contacts), read every control step.

    ## Rewards
    The increase, over the step, of the one-step env's fitness of the motion so far; the return
    of an episode equals the one-step fitness of the same motion (tested to 1e-6).

    ## Starting State
    The upright cube at rest, as the one-step env.

    ## Episode End
    ``terminated`` only when the simulation diverges (a mass faster than 50 m/s; the return is
    then the task's divergence fitness, -1); ``truncated`` after ``n_steps`` physics steps (670:
    134 control steps). Mr. Jello cannot fall.

    ## Info
    ``fitness`` (so far), ``steps`` (physics steps so far), ``diverged`` and the task's terms.

    ## Arguments
    ``task``, ``n_steps``, ``physics`` and the character keywords as :class:`MrJelloEnv`;
    ``frame_skip`` (5); ``command_tau`` (None: no lag); ``render_mode`` ("rgb_array").

    ## Version History
    - v1: ``command_tau=0.05`` by default: the commands follow the actions through the BSR
      controllers' own 50 ms lag, so an agent's first random actions do not throw the figure about
      (SB3's PPO with its defaults for 30,000 steps on Rex's v0: 3,913 of 3,957 episodes diverged,
      7.8 steps long on average; on v1 none of 221; ``python benchmarks/twin_versions.py``).
    - v0: initial release; the commands are the actions at once unless ``command_tau`` is given.
    """

    def __init__(self, task: str = "jump", frame_skip: int = DEFAULT_FRAME_SKIP, normalize_actions: bool = True,
                 render_mode: str | None = None, command_tau: float | None = None, **one_step: Any) -> None:
        EzPickle.__init__(self, task, frame_skip, normalize_actions, render_mode, command_tau, **one_step)
        if "scenarios" in one_step:
            raise ValueError(self._no_scenarios())
        env = MrJelloEnv(task, **one_step)
        super().__init__(env, frame_skip, render_mode, normalize_actions, command_tau)
        natural, rest_range = env.spec_data.natural_lengths, env.spec_data.rest_range
        self._spaces(natural * (1 - rest_range), natural * (1 + rest_range), MassSpringSenses.count(env.spec_data))

    @functools.cached_property
    def senses(self) -> MassSpringSenses:
        """What the twin observes of the lattice (made when first used, with the engine: bsr-gym list starts none)."""
        return MassSpringSenses(self.motion_env.body)

    def _start_command(self) -> np.ndarray:
        return self.motion_env.spec_data.natural_lengths

    def _no_scenarios(self) -> str:
        return f"{self._name()}: scenarios push and trip articulated figures; a mass-spring lattice takes none"

    def _start(self, scenario: Scenario | None) -> MassSpringMotion:
        if scenario is not None:
            raise ValueError(self._no_scenarios())
        motion = self.motion_env.body.motion(self.n_steps, self.timed)
        # rotations fitted a control step's frames at a time: compiled, 10x faster than numpy's SVD
        # at 5 frames a call, the same to 1e-15 (the one-step env keeps the numpy reference)
        motion.kinematics = CompiledKinematics
        return motion

    def _advance(self, target: np.ndarray) -> bool:
        return self.motion.advance(target)

    def _trajectory(self):
        return self.motion.trajectory()

    def _observe(self) -> np.ndarray:
        positions, i = self.motion.positions, self.motion.steps
        return self.senses.read(positions[i], positions[max(i - 1, 0)]).astype(np.float32)

    def _frame(self) -> np.ndarray:
        return self.motion_env._frame(self.motion.positions[self.motion.steps], live=True)
