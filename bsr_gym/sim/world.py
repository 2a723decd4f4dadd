"""One PyBullet physics client with gravity and a ground plane."""
from __future__ import annotations

import os
import tempfile
import time
import weakref
from dataclasses import dataclass


from bsr_gym.engines import pybullet as p
from bsr_gym.engines import require_pybullet
from bsr_gym.scenarios import Ground


@dataclass(frozen=True)
class PhysicsConfig:
    """Settings of the fixed-step simulation shared by every character.

    ``solver_iterations`` is below PyBullet's default of 50: the only constraints here are ground
    contacts of small spheres, which converge in a few iterations (see benchmarks/).
    PyBullet multiplies the friction coefficients of the two bodies in contact: the ground's 1.0
    makes each character's own coefficient the effective Coulomb friction (tested).
    """

    time_step: float = 1.0 / 240.0
    solver_iterations: int = 10
    gravity: float = 9.81
    ground_friction: float = 1.0

    def __post_init__(self) -> None:
        if not (self.time_step > 0 and self.solver_iterations >= 1 and self.gravity >= 0):
            raise ValueError(
                f"PhysicsConfig needs time_step > 0, solver_iterations >= 1, gravity >= 0; got {self}"
            )


class World:
    """A PyBullet client holding the ground: DIRECT (headless), or a GUI window.

    The ground is a plane, with or without bumps (:class:`bsr_gym.scenarios.Ground`, static
    blocks on it); one world has one ground for its whole life.
    Every call passes ``physicsClientId`` so several worlds can live in one process.
    """

    def __init__(self, config: PhysicsConfig = PhysicsConfig(), gui: bool = False, ground: Ground | None = None,
                 visuals: bool = True) -> None:
        require_pybullet("a PyBullet world")
        # visuals=False: bodies may skip what only rendering needs (a URDF robot's meshes: 200 MB for Laikago)
        self.config, self.gui, self.visuals = config, gui, visuals or gui
        self.terrain = ground if ground is not None else Ground()
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        # a world dropped without close() still frees its physics server (a URDF robot's is 100 MB)
        self._release = weakref.finalize(self, _disconnect, self.client)
        p.setGravity(0.0, 0.0, -config.gravity, physicsClientId=self.client)
        p.setPhysicsEngineParameter(
            fixedTimeStep=config.time_step,
            numSolverIterations=config.solver_iterations,
            physicsClientId=self.client,
        )
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=self.client)
        self.ground = p.createMultiBody(0.0, plane, physicsClientId=self.client)
        self.bumps = None if self.terrain.flat else self._bumps()
        p.changeDynamics(
            self.ground, -1, lateralFriction=config.ground_friction, physicsClientId=self.client
        )
        self.step_seconds = 0.0  # accumulated by the timed stepper only (benchmarks)

    def _bumps(self) -> int:
        """One static body holding every block of the terrain (a compound shape loaded from a URDF
        written to a temporary folder: PyBullet's own compound call takes 16 shapes, and a static
        body per 16 blocks cost about 1 us per body and step)."""
        centres, half = self.terrain.blocks()
        boxes = "".join(f'<collision><origin xyz="{x!r} {y!r} {z!r}"/><geometry><box size="{2 * a!r} {2 * b!r} {2 * c!r}"/>'
                        f"</geometry></collision>\n" for (x, y, z), (a, b, c) in zip(centres.tolist(), half.tolist()))
        urdf = ('<robot name="bumps"><link name="bumps"><inertial><mass value="0"/>'
                '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>\n' + boxes + "</link></robot>")
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "bumps.urdf")
            with open(path, "w") as handle:
                handle.write(urdf)
            body = p.loadURDF(path, useFixedBase=True, physicsClientId=self.client)
        p.changeDynamics(body, -1, lateralFriction=self.config.ground_friction, physicsClientId=self.client)
        return body

    def stepper(self, timed: bool = False):
        """The function the hot loop calls once per physics step.

        ``timed=True`` wraps it to accumulate the wall time spent inside ``stepSimulation``
        in ``self.step_seconds``, which is how benchmarks split an evaluation's time.
        """
        step, client = p.stepSimulation, self.client
        if self.gui:  # watched in a window: play in real time
            dt = self.config.time_step

            def real_time_step() -> None:
                step(physicsClientId=client)
                time.sleep(dt)

            return real_time_step
        if not timed:
            return lambda: step(physicsClientId=client)
        clock = time.perf_counter

        def timed_step() -> None:
            start = clock()
            step(physicsClientId=client)
            self.step_seconds += clock() - start

        return timed_step

    def close(self) -> None:
        self._release()  # at most once: a closed world is not disconnected again when collected
        self.client = None


def _disconnect(client: int) -> None:
    if p.isConnected(client):
        p.disconnect(client)
