"""Mr. Jello, the mass-spring cube, with the time-based mass-spring BSR controller."""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from gymnasium.utils import EzPickle

from bsr_gym.characters import MassSpringSpec, load_character
from bsr_gym.controllers.mass_spring_bsr import MassSpringGenome
from bsr_gym.engines import default_backend, say_fallback
from bsr_gym.envs.base import BSREnv, episode_steps, padded
from bsr_gym.registry import Registry
from bsr_gym.render import steps_per_frame
from bsr_gym.sim.mass_spring import MassSpringBody, MassSpringPainter
from bsr_gym.sim.world import PhysicsConfig, World
from bsr_gym.tasks.base import Task
from bsr_gym.tasks import task_entry

_CHUNK_BYTES = 4 << 20  # positions of the motions one batched simulation call holds
_SUMMARY_EVERY = 10  # steps between samples of the centre-of-mass path in info
PAPER_STEPS = 670  # physics steps of the paper's episode (2.79 s at 1/240 s), and the script's default period


def _pybullet_engine(spec: MassSpringSpec, physics: PhysicsConfig, gui: bool) -> MassSpringBody:
    return MassSpringBody(World(physics, gui=gui), spec)


def _numba_engine(spec: MassSpringSpec, physics: PhysicsConfig, gui: bool):
    from bsr_gym.sim.mass_spring_numba import NumbaMassSpring  # imports numba (half a second) only when asked

    if gui:
        raise ValueError("gui=True watches PyBullet simulate: it needs backend='pybullet' "
                         "(the numba backend renders with render_mode='rgb_array')")
    return NumbaMassSpring(spec, physics)


# backend name -> the engine that simulates the lattice (docs/backends.md)
ENGINES = Registry("backend", {"pybullet": _pybullet_engine, "numba": _numba_engine})


class MrJelloEnv(BSREnv, EzPickle):
    """Mr. Jello, 8 point masses and 24 springs, learns to jump, tumble or shuffle.

    ## Description
    The seed paper's mass-spring character (§3): a 0.5 m cube of eight 0.25 kg point masses joined
    by 12 edge springs and 12 face-diagonal springs. He moves by changing his springs' rest
    lengths. PyBullet integrates gravity, ground contact and Coulomb friction at a fixed time step;
    spring forces (stiffness and damping, one pair for edges, one for diagonals) are applied to
    the masses every step. One step of this env simulates the whole motion.

    ## Action Space
    ``Box(-1, 1, (250,), float32)`` with the defaults: the whole controller, 10 rules of
    ``[t_mid, rest length x 24]`` (``env.unwrapped.genome`` has the layout). ``t_mid`` maps onto
    ``[0, t_per]``; rest lengths onto ``natural x (1 ± 0.2)``. Every point decodes to a valid
    controller; entries outside [-1, 1] are clipped, non-finite entries raise ``ValueError``.

    ## Observation Space
    ``Box(0, 1, (1,), float32)``, always zero: the episode is decided by the action alone.

    ## Rewards
    The task's fitness, see :mod:`bsr_gym.tasks.mass_spring`:
    - ``jump``: peak clearance of the lowest mass + 0.1 x peak rise of the centre of mass (m).
    - ``tumble``: horizontal travel, credited only in proportion to rolling over (m).
    - ``shuffle``: horizontal travel until he first tilts past 30 degrees (m).
    - ``crawl``: travel along the lattice's length (x) minus half the sideways travel, until it
      first tilts past 30 degrees (m).
    A simulation that diverges (a mass faster than 50 m/s, or NaN) stops and scores -1.0 with
    ``info["diverged"] = True``.

    ## Starting State
    Upright cube at natural lengths, lowest masses resting on the ground, at rest. Deterministic.

    ## Episode End
    Every step terminates (``terminated=True``, ``truncated=False``). ``step`` may be called again
    without ``reset``: each evaluation starts from the same state.

    ## Info
    The fitness terms, ``diverged``, ``steps`` simulated, and ``com_path``: the centre of mass
    every 10 steps, shape (n, 3).

    ## Backends
    ``backend="pybullet"`` (the default where PyBullet is installed, and the reference): PyBullet
    integrates the masses; without PyBullet the default is numba.
    ``backend="numba"``: the same physics in compiled loops, many controllers per call
    (``env.unwrapped.step_batch``), about a hundred times faster; centre-of-mass paths agree with
    PyBullet's to about 1e-8 m (docs/backends.md has the measured agreement and speed).

    ## Rendering
    ``gui=True`` simulates in PyBullet's window in real time instead (needs a display).
    ``render_mode="rgb_array"`` (the last frame) or ``"rgb_array_list"`` (every frame of the last
    motion at 30 fps): PyBullet's CPU renderer, headless, a camera following the centre of mass.

    ## Arguments
    ``character`` (a mass-spring character file, its name, parsed JSON or spec; default
    "mr_jello"; the worm is "worm", ``BSR/WormCrawl-v0``; docs/characters.md), ``task`` ("jump",
    "tumble", "shuffle", "crawl"), ``n_rules`` (10), ``t_per`` (seconds; default the
    episode length, i.e. aperiodic), ``n_steps`` (670), ``physics`` (a :class:`PhysicsConfig`:
    time step 1/240 s, solver iterations), ``backend`` ("pybullet" or "numba"), and any field of the character's
    :class:`MassSpringSpec` as a keyword (``edge_stiffness=200.0``, ``rest_range=0.3`` ...).

    ## Version History
    - v0: initial release.
    """

    env_name = "MrJello"

    def __init__(
        self,
        task: str = "jump",
        n_rules: int = 10,
        t_per: float | None = None,
        n_steps: int | None = None,
        physics: PhysicsConfig = PhysicsConfig(),
        render_mode: str | None = None,
        gui: bool = False,
        horizon: float | None = None,
        character: Any = "mr_jello",
        backend: str | None = None,
        **overrides: Any,
    ) -> None:
        EzPickle.__init__(self, task, n_rules, t_per, n_steps, physics, render_mode, gui, horizon, character, backend,
                          **overrides)
        defaulted, backend = backend is None, default_backend("mass_spring") if backend is None else backend
        ENGINES.lookup(backend)
        entry = task_entry(task, "mass_spring")
        spec = load_character(character, kinds=(MassSpringSpec,))
        fields = {f.name for f in dataclasses.fields(MassSpringSpec)} - {"name", "nodes", "springs", "spring_kinds"}
        unknown = set(overrides) - fields
        if unknown:
            raise ValueError(f"unknown mass-spring parameters {sorted(unknown)}; valid: {sorted(fields)}")
        self.spec_data: MassSpringSpec = dataclasses.replace(spec, **overrides)
        self.n_steps = episode_steps(n_steps, horizon, physics.time_step, PAPER_STEPS)
        # the paper's script spans its 670-step episode (aperiodic); a longer episode repeats it
        period = t_per or PAPER_STEPS * physics.time_step
        super().__init__(
            MassSpringGenome(n_rules, self.spec_data.natural_lengths, self.spec_data.rest_range, period), render_mode,
        )
        self.character = self.spec_data  # the figure, as every env calls it
        self.task: Task = entry.make(self.spec_data)
        self.env_name = f"{spec.name}[{task}]"
        self.physics, self.backend = physics, backend
        self._body, self._gui = None, gui  # the engine is started at first use (bsr-gym list starts none)
        self._painter = None
        if gui:  # a window opens when the env is made, as it was asked for
            self.body  # noqa: B018
        if defaulted:
            say_fallback("mass_spring")

    @property
    def body(self):
        """The engine that simulates: a PyBullet body (in :attr:`world`) or the numba engine."""
        if self._body is None:
            self._body = ENGINES[self.backend](self.spec_data, self.physics, self._gui)
        return self._body

    @property
    def world(self):
        """The PyBullet world of the body, or None (the numba engine has none: frames have a world of their own)."""
        return getattr(self.body, "world", None)

    def play(self, vector: np.ndarray, scenario=None, timed: bool = False):
        return self.body.play_batch(self.genome, vector[None], self.n_steps, timed)[0]

    def evaluate_batch(self, vectors: np.ndarray) -> list[tuple[float, dict[str, Any]]]:
        """(fitness, info) of each controller of ``vectors`` (already valid): on the numba backend
        one simulation call for the whole batch. Each result is the one :meth:`evaluate` gives
        (the same call with a batch of one), whatever else is in the batch."""
        # in chunks whose motions fit in a few MB: simulated, scored and let go while the cache holds them
        per_motion = (self.n_steps + 1) * len(self.body.start) * 3 * 8
        chunk = max(1, _CHUNK_BYTES // per_motion)
        results = []
        for first in range(0, len(vectors), chunk):
            for trajectory in self.body.play_batch(self.genome, vectors[first:first + chunk], self.n_steps):
                self.last_trajectory = trajectory
                results.append(self.score(trajectory, **self.summary()))
        return results

    def summary(self) -> dict[str, Any]:
        positions = self.last_trajectory.positions
        return {"steps": len(positions) - 1,
                "com_path": padded(self.last_trajectory.com[::_SUMMARY_EVERY], self.n_steps // _SUMMARY_EVERY + 1
                                   ).astype(np.float32)}

    def motion_frames(self) -> list[np.ndarray]:
        trajectory = self.last_trajectory
        every = steps_per_frame(self.physics.time_step, self.metadata["render_fps"])
        return [self._frame(x) for x in trajectory.positions[::every]]

    def start_frame(self) -> np.ndarray:
        return self._frame(self.body.start)

    def _frame(self, positions: np.ndarray, live: bool = False) -> np.ndarray:
        if self._painter is None:
            # the numba backend draws with PyBullet's renderer in a world of its own, made now
            drawn = self.body if self.world is not None else _pybullet_engine(self.spec_data, self.physics, False)
            self._painter = MassSpringPainter(drawn.world, drawn)
        # the numba backend's drawing world simulates nothing: move its spheres for every frame
        return self._painter.frame(positions, live and self.backend == "pybullet")

    def close(self) -> None:
        if self._body is not None and self.world is not None:
            self.world.close()
        if self._painter is not None:
            self._painter.world.close()  # the numba backend's drawing world (for PyBullet's, closed already)
        super().close()


MassSpringEnv = MrJelloEnv  # the same env for any lattice: character= a mass-spring file
