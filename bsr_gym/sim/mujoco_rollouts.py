"""Time-based motions of a MuJoCo figure in batches through ``mujoco.rollout``, read as the step
loop (:class:`bsr_gym.sim.mujoco_body.MujocoMotion`) would have recorded them."""
from __future__ import annotations

import mujoco
import numpy as np

from bsr_gym.sim.mujoco_body import MujocoBody, _xyzw
from bsr_gym.sim.rods import CHECK_EVERY, ArticulatedTrajectory, FigureState, blew_up, fallen


class Rollouts:
    """Open-loop motions of one :class:`MujocoBody` in batches through ``mujoco.rollout``: every
    physics step in MuJoCo's C loop (and ``threads`` threads), the samples, checks and trajectory
    of :class:`MujocoMotion` read afterwards from the states it returns. The same start and
    commands give the same trajectory as the step loop, bit for bit (tests/test_mujoco.py); a
    motion that falls early is simulated to the end and cut where the loop would have stopped."""

    def __init__(self, body: MujocoBody, threads: int = 1) -> None:
        from mujoco import rollout

        self.body, self._rollout = body, rollout
        m = body.model
        self._datas = [mujoco.MjData(m) for _ in range(max(1, int(threads)))]
        self._scratch = mujoco.MjData(m)
        self._spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self._qpos = 1  # the state is time, qpos, qvel, ...
        self._qvel = 1 + m.nq

    def run(self, commands: np.ndarray, start: FigureState, stop_on_fall: bool = True,
            track_feet: bool = False) -> list[ArticulatedTrajectory]:
        """Trajectories of the motions from ``start`` under ``commands`` (B, n_steps, angles)."""
        body, m = self.body, self.body.model
        commands = np.asarray(commands, float)
        n = commands.shape[1]
        initial = body.state_vector(start)
        warmstart = body.data.qacc_warmstart.copy()  # as restore() left it: what the loop starts from
        control = np.zeros((len(commands), n, m.nu))
        control[:, :, body.actuators] = commands
        states, _ = self._rollout.rollout(m, self._datas, initial[None], control, control_spec=mujoco.mjtState.mjSTATE_CTRL,
                                          initial_warmstart=warmstart[None])
        checks = np.unique(np.append(np.arange(CHECK_EVERY, n + 1, CHECK_EVERY), n))
        return [self._trajectory(states[b], checks, start, commands[b], stop_on_fall, track_feet)
                for b in range(len(commands))]

    def _trajectory(self, states: np.ndarray, checks: np.ndarray, start: FigureState, commands: np.ndarray,
                    stop_on_fall: bool, track_feet: bool) -> ArticulatedTrajectory:
        body, d = self.body, self._scratch
        spec, dt = body.spec, body.world.config.time_step
        fall_z = spec.fall_height * body.start_position[2]
        # MuJoCo resets a state that blew up (time back to 0): the loop's warnings, here
        reset = np.flatnonzero(states[:, 0] < (np.arange(len(states)) + 0.5) * dt)
        blown = reset[0] + 1 if len(reset) else len(states) + 1
        qpos, qvel = states[:, self._qpos:self._qvel], states[:, self._qvel:self._qvel + body.model.nv]
        samples, feet, fell, diverged = [], [], False, False
        body.restore(start)
        samples.append((0, body.center_of_mass(), tuple(body.data.qpos[0:3].tolist()), _xyzw(body.data.qpos[3:7])))
        if track_feet:
            feet.append(body.foot_positions())
        end = checks[-1]
        for i in checks:
            q = qpos[i - 1]
            d.qpos[:] = q
            mujoco.mj_kinematics(body.model, d)
            position, orientation = tuple(q[0:3].tolist()), _xyzw(q[3:7])
            samples.append((int(i), body.center_of_mass(d), position, orientation))
            if track_feet:
                feet.append(body.foot_positions(d))
            if i >= blown or blew_up(qvel[i - 1][body.dofs], position):
                diverged, end = True, i
                break
            if fallen(spec, position, orientation, fall_z):
                fell = True
                if stop_on_fall:
                    end = i
                    break
        final = None
        if not diverged:
            mujoco.mj_setState(body.model, body.data, states[end - 1], self._spec)
            final = body.get_state(commands[end - 1])
        return ArticulatedTrajectory(
            times=np.array([s[0] for s in samples]) * dt, com=np.array([s[1] for s in samples]),
            root_position=np.array([s[2] for s in samples]), root_orientation=np.array([s[3] for s in samples]),
            steps=samples[-1][0], fell=fell, diverged=diverged, final=final, poses=[],
            feet=np.array(feet) if track_feet else None)
