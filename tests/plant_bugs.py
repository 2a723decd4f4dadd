"""Mutation testing by planted bugs: does the suite notice the one-line changes a developer could make?

    python tests/plant_bugs.py              # every mutant: killed (a test failed) or SURVIVED
    python tests/plant_bugs.py --only fall-tilt sense-filter

Each mutant is one textual change in a copy of the repository (``git ls-files`` into a
temporary folder; the working tree is never touched), and the tests that should notice it are
run against that copy (``PYTHONPATH`` points at it, so subprocesses import it too). A mutant
that survives names a behaviour no test pins; review each survivor, and either add a test or say
in the notes why the change is harmless. Exit status 1 if any survived.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]  # pytest node ids or -k expressions after "::" are not used: plain paths and -k
    select: str = ""  # a -k expression


MUTANTS = (
    Mutant("twin-scenario-pushes", "bsr_gym/envs/per_step.py",
           "kicks = push_schedule(stage.body, scenario.pushes, dt) if scenario is not None and scenario.pushes else None",
           "kicks = None", ("tests/test_scenarios.py",), "twin or neural"),
    Mutant("twin-scenario-ground", "bsr_gym/envs/per_step.py", "ground = Ground() if scenario is None else scenario.ground",
           "ground = Ground()", ("tests/test_scenarios.py",), "twin"),
    Mutant("twin-scenario-draw", "bsr_gym/envs/per_step.py",
           "scenario = self.scenarios[self.np_random.integers(len(self.scenarios))]",
           "scenario = self.scenarios[0]", ("tests/test_scenarios.py",), "draws_one"),
    Mutant("agent-scenario-evaluation", "optimizers/agents/twin_episodes.py",
           'for scenario in env_kwargs.get("scenarios") or [None]:',
           'for scenario in (env_kwargs.get("scenarios") or [None])[:1]:', ("tests/test_scenarios.py",), "judged_on_each"),
    Mutant("portable-tau", "bsr_gym/controllers/time_bsr.py", "tau = math.exp(float(from_unit(block[-1], *self.log_tau)))",
           "tau = float(np.exp(from_unit(block[-1], *self.log_tau)))", ("tests/test_portable_numerics.py",)),
    Mutant("portable-decay", "bsr_gym/controllers/schedule.py", "decay = powers(math.exp(-dt / taus[rule]), end - begin)",
           "decay = np.exp(-dt / taus[rule]) ** np.arange(1, end - begin + 1)", ("tests/test_portable_numerics.py",)),
    Mutant("portable-sense-filter", "bsr_gym/sim/senses.py", "self.keep = period, math.exp(-period / FILTER_TAU)",
           "self.keep = period, np.exp(-period / FILTER_TAU)", ("tests/test_portable_numerics.py",)),
    Mutant("command-lag-start", "bsr_gym/envs/per_step.py", "self._commanded = np.array(self._start_command(), float)",
           "self._commanded = np.zeros(len(self._start_command()))", ("tests/test_command_lag.py",)),
    Mutant("command-lag-per-action", "bsr_gym/envs/per_step.py",
           "commanded + self._lag * (target - commanded)",
           "commanded + self._lag * 5 * (target - commanded)",
           ("tests/test_command_lag.py",)),
    Mutant("running-score-unwrap", "bsr_gym/tasks/articulated.py", "if abs(dd) >= np.pi else 0.0",
           "if abs(dd) >= 10 else 0.0", ("tests/test_per_step.py",), "running_score"),
    Mutant("resume-in-flight", "optimizers/agents/twin_episodes.py", 'for action in episode["actions"]:',
           'for action in episode["actions"][:-1]:', ("tests/test_per_step.py",), "killed and ppo"),
    Mutant("fall-tilt", "bsr_gym/characters/articulated.py", "fall_tilt_cos: float = 0.5",
           "fall_tilt_cos: float = 0.26", ("tests/test_physics_pins.py",), "tilted"),
    Mutant("sense-filter", "bsr_gym/sim/senses.py",
           "value = normalized if first else normalized + (filtered[k] - normalized) * keep", "value = normalized",
           ("tests/test_physics_pins.py",), "filter"),
    Mutant("jello-friction-1", "bsr_gym/characters/data/mr_jello.json", '"friction": 0.8,', '"friction": 1.0,',
           ("tests/test_physics_pins.py",), "friction"),
    Mutant("jello-friction-5", "bsr_gym/characters/data/mr_jello.json", '"friction": 0.8,', '"friction": 5.0,',
           ("tests/test_physics_pins.py",), "friction"),
    Mutant("table-1-row", "optimizers/searches/mutation.py", '(0.1, "creep", ParamKind.TIME, "one"),',
           '(0.1, "randomize", ParamKind.TIME, "one"),', ("tests/test_optimizers.py",), "table_1"),
    Mutant("specificity-one-pass", "optimizers/searches/mutation.py", "for _ in range(60):  # halve",
           "for _ in range(1):  # halve", ("tests/test_sensor_bsr.py",), "relevance"),
    Mutant("arbitration-least-specific", "bsr_gym/controllers/sensor_bsr.py",
           "        if log_volume[rule] >= smallest:\n", "        if chosen >= 0 and log_volume[rule] <= smallest:\n",
           ("tests/test_sensor_bsr.py",), "arbitration"),
    Mutant("mujoco-contact-three-edges", "bsr_gym/sim/mujoco_body.py", ") + efc_force[address + 3]", ")",
           ("tests/test_mujoco.py",), "contact_forces"),
    Mutant("resume-keeps-stale-rows", "optimizers/driver.py",
           "self.folder.rewrite_history(self.history[:self.done])  # drop rows", "pass  # drop rows", ("tests/test_runs.py",), "kill_9"),
    Mutant("contacts-carried-over", "bsr_gym/sim/articulated.py",
           "        p.performCollisionDetection(physicsClientId=c)\n        self.set_state(state)",
           "        self.set_state(state)", ("tests/test_env_contract.py",), "does_not_depend"),
    Mutant("push-backwards", "bsr_gym/sim/articulated.py", "np.add(linear, dv)", "np.subtract(linear, dv)",
           ("tests/test_scenarios.py",), "velocity_push"),
    Mutant("aggregate-min-is-mean", "bsr_gym/scenarios.py", "return float(np.min(fitnesses))",
           "return float(np.mean(fitnesses))", ("tests/test_scenarios.py",), "aggregate"),
    Mutant("checkpoint-pickles-read", "optimizers/saved_state.py", "np.load(io.BytesIO(data), allow_pickle=False)",
           "np.load(io.BytesIO(data), allow_pickle=True)", ("tests/test_trust.py",), "pickled_array"),
    Mutant("state-sets-methods", "optimizers/saved_state.py",
           'if not name.isidentifier() or name.startswith("__") or callable(getattr(type(obj), name, None)):',
           "if False:", ("tests/test_trust.py",), "methods"),
    Mutant("agent-data-unpickled", "optimizers/agents/agent_files.py", 'device="cpu", load_data=False)',
           'device="cpu", load_data=True)', ("tests/test_trust.py",), "weights_not_its_pickles"),
    Mutant("write-through-symlink", "optimizers/run_folder.py",
           "temporary.unlink(missing_ok=True)  # a link left there", "pass  # a link left there",
           ("tests/test_trust.py",), "symlink"),
    Mutant("studio-any-host", "bsr_gym/viewer/studio.py", "if _host_name(request.host) not in hosts:",
           "if False:", ("tests/test_studio_trust.py",), "another_host"),
    Mutant("file-may-open-a-window", "bsr_gym/inputs.py", 'NOT_FROM_FILES = ("gui", "render_mode")',
           'NOT_FROM_FILES = ("render_mode",)', ("tests/test_trust.py", "tests/test_trust_inputs.py"),
           "window or bad_vector"),
    Mutant("character-range-unchecked", "bsr_gym/characters/files.py", "    if outside.size:",
           "    if False:", ("tests/test_trust_inputs.py",), "character"),
    Mutant("no-folder-lock", "optimizers/run_folder.py", "fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)", "pass",
           ("tests/test_run_safety.py",), "two_processes"),
    Mutant("no-parent-damping-cap", "bsr_gym/sim/rods.py", "0.08 * inertia / dt), parent_cap)",
           "0.08 * inertia / dt), np.inf)", ("tests/test_articulated.py",), "chatter"),
    Mutant("alive-bonus-halved", "bsr_gym/tasks/__init__.py", "fall_penalty=1.0, alive_bonus=1.0,",
           "fall_penalty=1.0, alive_bonus=0.5,", ("tests/test_articulated.py",), "unstable"),
    Mutant("foot-up-3cm", "bsr_gym/tasks/footfalls.py", "FOOT_DOWN, FOOT_UP = 0.005, 0.02", "FOOT_DOWN, FOOT_UP = 0.005, 0.03",
           ("tests/test_metrics.py",), "footfall"),
    Mutant("cmaes-minimizes-fitness", "optimizers/searches/cmaes.py", "self._told_f.extend(-fitness)", "self._told_f.extend(fitness)",
           ("tests/test_optimizers.py",), "beat_random and cmaes"),
    Mutant("workers-outlive-parent", "optimizers/evaluation.py", "    exit_with_parent(parent)\n", "",
           ("tests/test_run_safety.py",), "parent"),
    Mutant("bench-workers-outlive-driver", "bsr_gym/suites/run.py", "initializer=exit_with_parent,", "initializer=None,",
           ("tests/test_run_safety.py",), "parent"),
    Mutant("start-push-ignored", "bsr_gym/envs/articulated.py", "        if push is None:\n            return state",
           "        if True:\n            return state", ("tests/test_scenarios.py",), "start_push"),
    # the next ones are not aimed at one test: which file catches them, if any?
    Mutant("period-a-quarter", "bsr_gym/controllers/kinds.py", "t_per or PAPER_STEPS * dt / 5)",
           "t_per or PAPER_STEPS * dt / 4)", ("tests/test_articulated.py", "tests/test_scenarios.py")),
    Mutant("divergence-at-2000-rad-s", "bsr_gym/sim/rods.py", "DIVERGENCE_JOINT_SPEED = 95.0",
           "DIVERGENCE_JOINT_SPEED = 2000.0", ("tests/test_articulated.py", "tests/test_env_contract.py",
                                              "tests/test_physics_pins.py")),
    Mutant("relevance-margin-wider", "optimizers/searches/mutation.py", "rng.uniform(0.02, 0.15, genome.n_senses)",
           "rng.uniform(0.2, 0.5, genome.n_senses)", ("tests/test_sensor_bsr.py",)),
    Mutant("numba-friction-cone-halved", "bsr_gym/sim/mass_spring_numba.py", "grip = friction * normal",
           "grip = 0.5 * friction * normal", ("tests/test_backends.py",), "contact_and_friction"),
    Mutant("numba-no-speculative-contact", "bsr_gym/sim/mass_spring_numba.py",
           "target = -depth / dt if depth > 0.0 else", "target = 0.0 if depth > 0.0 else", ("tests/test_backends.py",),
           "contact_and_friction or random_controllers"),
    Mutant("numba-lag-restarts-from-natural", "bsr_gym/sim/mass_spring_numba.py", "                    held[:] = rest\n",
           "                    held[:] = natural\n", ("tests/test_backends.py",), "commands_computed"),
    Mutant("numba-kabsch-no-reflection-fix", "bsr_gym/sim/kabsch_numba.py", "                u[:, 2] = -u[:, 2]",
           "                pass", ("tests/test_backends.py",), "kinematics"),
    Mutant("numba-batch-shares-state", "bsr_gym/sim/mass_spring_numba.py", "        rule, run = -1, 0\n",
           "        run = 0\n", ("tests/test_backends.py",), "batches_change"),
    Mutant("walk-drift-weight", "bsr_gym/tasks/__init__.py", '"walk", side_weight=0.5,', '"walk", side_weight=0.25,',
           ("tests/test_articulated.py", "tests/test_scenarios.py")),
    Mutant("cpu-without-workers", "optimizers/driver.py", "time.process_time() - self._cpu_start + self.evaluator.worker_cpu",
           "time.process_time() - self._cpu_start", ("tests/test_optimizers.py",), "cpu_time"),
    Mutant("cpu-restarts-on-resume", "optimizers/run_folder.py", '_UNKNOWN = {"steps": -1, "cpu": np.nan}',
           '_UNKNOWN = {"steps": -1, "cpu": 0.0}', ("tests/test_runs.py",), "cpu_column"),
    # what each search accepts or selects (tests/test_search_rules.py)
    Mutant("shc-refuses-ties", "optimizers/searches/hill_climbing.py", "        return new >= old\n", "        return new > old\n",
           ("tests/test_search_rules.py",), "climber"),
    Mutant("sa-keeps-worse-always", "optimizers/searches/annealing.py", "np.exp(-(old - new) / self.temperature)",
           "np.exp(-(new - old) / self.temperature)", ("tests/test_search_rules.py",), "annealing"),
    Mutant("sa-cools-too-slowly", "optimizers/searches/annealing.py", "(1.0 / max(length - 1, 1))", "(1.0 / max(length, 1))",
           ("tests/test_search_rules.py",), "cools"),
    Mutant("sphc-favours-the-worst", "optimizers/searches/population.py", "weights = np.arange(n, 0, -1, dtype=float)",
           "weights = np.arange(1, n + 1, dtype=float)", ("tests/test_search_rules.py",), "selection"),
    Mutant("sphc-deletes-the-best", "optimizers/searches/population.py", "del self.ranked[self.size :]",
           "del self.ranked[: len(self.ranked) - self.size]", ("tests/test_search_rules.py",), "population or mutant"),
    Mutant("sphc-random-selects-by-rank", "optimizers/searches/population.py", 'selection = "uniform"', 'selection = "rank"',
           ("tests/test_search_rules.py",), "selection"),
    Mutant("best-so-far-keeps-the-last-tie", "optimizers/base.py", "if fitness[best] > self.best_fitness:",
           "if fitness[best] >= self.best_fitness:", ("tests/test_search_rules.py",), "random_search"),
    Mutant("cmaes-descends", "optimizers/searches/cmaes.py", "self._told_f.extend(-fitness)", "self._told_f.extend(fitness)",
           ("tests/test_search_rules.py",), "cmaes"),
    # what each task scores (tests/test_task_scores.py)
    Mutant("turn-either-side", "bsr_gym/tasks/articulated.py", 'abs(t["turn_deg"] - self.target)',
           'abs(abs(t["turn_deg"]) - abs(self.target))', ("tests/test_task_scores.py",), "turn"),
    Mutant("turn-bar-at-90", "bsr_gym/metrics.py", 'getattr(figure.task, "target", 90.0)', "90.0",
           ("tests/test_task_scores.py",), "turn_bar"),
    Mutant("heading-at-the-end", "bsr_gym/tasks/articulated.py", "ahead = np.array([np.cos(yaw_first), np.sin(yaw_first)])",
           "ahead = np.array([np.cos(yaw_last), np.sin(yaw_last)])", ("tests/test_task_scores.py",), "heading"),
    Mutant("biped-keeps-distance-on-a-fall", "bsr_gym/tasks/articulated.py",
           'gained = 0.0 if self.forfeit_on_fall and t["fell"] else t["forward"]', 'gained = t["forward"]',
           ("tests/test_task_scores.py",), "biped"),
    Mutant("bound-pays-for-falls", "bsr_gym/tasks/__init__.py", 'partial(Locomotion, "bound", fall_penalty=0.0)',
           'partial(Locomotion, "bound", fall_penalty=1.0)', ("tests/test_task_scores.py",), "bound"),
    Mutant("jump-rise-weighed-double", "bsr_gym/tasks/mass_spring.py",
           "rise = float(com_z.max() - com_z[0])\n        return clearance + 0.1 * rise",
           "rise = float(com_z.max() - com_z[0])\n        return clearance + 0.2 * rise", ("tests/test_task_scores.py",),
           "jump"),
    Mutant("tumble-rolls-backwards", "bsr_gym/tasks/mass_spring.py", "axis = np.array([-travel[1], travel[0], 0.0])",
           "axis = np.array([travel[1], -travel[0], 0.0])", ("tests/test_task_scores.py",), "tumble"),
    Mutant("shuffle-counts-after-tipping", "bsr_gym/tasks/mass_spring.py",
           "distance = float(np.hypot(*(com[until, :2] - com[0, :2])))",
           "distance = float(np.hypot(*(com[-1, :2] - com[0, :2])))", ("tests/test_task_scores.py",), "shuffle"),
    Mutant("crawl-drift-signed", "bsr_gym/tasks/mass_spring.py", "float(forward - 0.5 * abs(sideways))",
           "float(forward - 0.5 * sideways)", ("tests/test_task_scores.py",), "crawl"),
    # what each controller kind decodes and commands (tests/test_decoding.py)
    Mutant("sensor-box-unsorted", "bsr_gym/controllers/sensor_bsr.py", "low, high = np.minimum(a, b), np.maximum(a, b)",
           "low, high = a, b", ("tests/test_decoding.py",), "sensor"),
    Mutant("time-rule-begins-late", "bsr_gym/controllers/time_bsr.py", 'side="right") - 1]', 'side="left") - 1]',
           ("tests/test_decoding.py",), "time_rule"),
    Mutant("time-begin-in-half-the-period", "bsr_gym/controllers/time_bsr.py",
           "from_unit(block[0], 0.0, self.t_per))", "from_unit(block[0], 0.0, self.t_per / 2))",
           ("tests/test_decoding.py",), "time_controllers"),
    Mutant("time-lag-at-twice-tau", "bsr_gym/controllers/schedule.py", "decay = powers(math.exp(-dt / taus[rule]), end - begin)",
           "decay = powers(math.exp(-dt / (2 * taus[rule])), end - begin)", ("tests/test_decoding.py",), "time_constant"),
    Mutant("mirror-not-half-a-period-later", "bsr_gym/controllers/time_bsr.py", "AngleRule(r.t_begin + half.t_per,",
           "AngleRule(r.t_begin,", ("tests/test_decoding.py",), "symmetric"),
    Mutant("mass-spring-never-wraps", "bsr_gym/controllers/mass_spring_bsr.py",
           "distance = np.minimum(distance, self.t_per - distance)", "distance = distance",
           ("tests/test_decoding.py",), "mass_spring"),
    Mutant("mass-spring-half-the-range", "bsr_gym/controllers/mass_spring_bsr.py",
           "self.natural * (1 - rest_range), self.natural * (1 + rest_range)",
           "self.natural * (1 - rest_range / 2), self.natural * (1 + rest_range / 2)", ("tests/test_decoding.py",),
           "mass_spring"),
    Mutant("policy-weights-unscaled", "bsr_gym/envs/policy_search.py", "block[:, :n_in] / np.sqrt(n_in)", "block[:, :n_in]",
           ("tests/test_decoding.py",), "neural"),
    # the constants each engine runs with (tests/test_engine_constants.py)
    Mutant("pybullet-200-hz", "bsr_gym/sim/world.py", "time_step: float = 1.0 / 240.0", "time_step: float = 1.0 / 200.0",
           ("tests/test_engine_constants.py",), "pybullet_steps"),
    Mutant("pybullet-20-iterations", "bsr_gym/sim/world.py", "solver_iterations: int = 10", "solver_iterations: int = 20",
           ("tests/test_engine_constants.py",), "pybullet_steps"),
    Mutant("gravity-9-8", "bsr_gym/sim/world.py", "gravity: float = 9.81", "gravity: float = 9.8",
           ("tests/test_engine_constants.py",), "gravity"),
    Mutant("pd-damping-from-twice-the-time", "bsr_gym/sim/rods.py", "np.minimum(kp * spec.damping_time,",
           "np.minimum(kp * 2 * spec.damping_time,", ("tests/test_engine_constants.py",), "damping_time"),
    Mutant("pd-gain-cap-looser", "bsr_gym/sim/rods.py", "kp = np.minimum(torque / spec.saturation, 0.1 * inertia / dt**2)",
           "kp = np.minimum(torque / spec.saturation, 0.2 * inertia / dt**2)", ("tests/test_engine_constants.py",),
           "pd_torques"),
    Mutant("mujoco-runge-kutta", "bsr_gym/sim/mjcf.py", 'integrator: str = "Euler"', 'integrator: str = "RK4"',
           ("tests/test_engine_constants.py",), "mujoco"),
    Mutant("mujoco-damping-doubled", "bsr_gym/sim/mjcf.py", 'kv="{d!r}"', 'kv="{2 * d!r}"',
           ("tests/test_engine_constants.py",), "mujoco"),
    Mutant("numba-gravity-weaker", "bsr_gym/sim/mass_spring_numba.py", "config.gravity, friction, config.time_step, spec.radius)",
           "0.9 * config.gravity, friction, config.time_step, spec.radius)", ("tests/test_engine_constants.py",), "jello"),
    Mutant("push-a-step-late", "bsr_gym/sim/pushes.py", "first = int(round(push.time / dt))",
           "first = int(round(push.time / dt)) + 1", ("tests/test_engine_constants.py",), "push"),
    Mutant("world-never-released", "bsr_gym/sim/world.py", "self._release = weakref.finalize(self, _disconnect, self.client)",
           "self._release = lambda client=self.client: _disconnect(client)", ("tests/test_env_contract.py",), "dropped"),
    Mutant("affine-response-about-the-low-corner", "bsr_gym/controllers/sensor_affine.py",
           "self.centre = (self.low + self.high) / 2", "self.centre = self.low", ("tests/test_sensor_affine.py",), "answers"),
    Mutant("affine-new-rule-keeps-gains", "bsr_gym/controllers/sensor_affine.py", "        x[self.response_slices(rule)[1]] = 0.0",
           "        pass", ("tests/test_sensor_affine.py",), "relevance"),
    Mutant("foot-placement-offset-from-the-swing-foot", "bsr_gym/controllers/foot_placement.py",
           "d = heading @ (np.array(state.base_position[:2]) - feet[self.stance, :2])",
           "d = heading @ (np.array(state.base_position[:2]) - feet[swing, :2])", ("tests/test_foot_placement.py",), "aims"),
    Mutant("foot-placement-trades-before-half-a-swing", "bsr_gym/controllers/foot_placement.py",
           "if (phase > 0.5 and feet[swing, 2] < 0.01) or phase > 1.5:",
           "if (phase > 0.25 and feet[swing, 2] < 0.01) or phase > 1.5:", ("tests/test_foot_placement.py",), "trades"),
    Mutant("foot-placement-gains-off-their-ranges", "bsr_gym/controllers/foot_placement.py",
           "gains = from_unit(np.asarray(vector, float), self.low, self.high)",
           "gains = from_unit(np.asarray(vector, float), self.low, self.high * 0.9)", ("tests/test_foot_placement.py",), "linearly"),
    Mutant("camera-ground-half-a-row-off", "bsr_gym/render.py", "1.0 - 2.0 * (v + 1.0) / self.height",
           "1.0 - 2.0 * (v + 0.5) / self.height", ("tests/test_render.py",), "draws_the_ground"),
    Mutant("camera-ground-squares-swapped", "bsr_gym/render.py", "light = np.remainder(x, 2.0, out=x) == 1.0",
           "light = np.remainder(x, 2.0, out=x) == 0.0", ("tests/test_render.py",), "draws_the_ground"),
    Mutant("bench-score-against-the-mean", "bsr_gym/suites/report.py", "zero = float(np.median(floor)) if len(floor) else math.nan",
           "zero = float(np.mean(floor)) if len(floor) else math.nan", ("tests/test_bench_suites.py",), "normalized"),
    Mutant("bench-best-at-past-the-budget", "bsr_gym/suites/records.py", "            if used > budget:",
           "            if used > budget + 1:", ("tests/test_bench_suites.py",), "curve"),
    Mutant("bench-runtime-of-the-last-point", "bsr_gym/suites/records.py",
           "return next((float(used) for used, value in self.points if value >= target), math.inf)",
           "return next((float(used) for used, value in reversed(self.points) if value >= target), math.inf)",
           ("tests/test_bench_suites.py",), "curve or runtimes"),
    Mutant("bench-finished-cell-run-again", "bsr_gym/suites/run.py", "    if folder.is_dir() and run.finished:",
           "    if False:", ("tests/test_bench_suites.py",), "killed"),
    Mutant("bench-steps-counted-as-evaluations", "bsr_gym/suites/records.py",
           'spent = np.arange(1, len(history) + 1) if unit == "evaluations" else',
           "spent = np.arange(1, len(history) + 1) if True else", ("tests/test_bench_suites.py",), "steps"),
    Mutant("bench-agent-on-the-search-env", "bsr_gym/suites/suite.py", "            if optimizer in sb3_agents():",
           "            if optimizer not in sb3_agents():", ("tests/test_bench_suites.py",), "steps"),
)


def copy_repository(to: Path) -> None:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for name in filter(lambda name: (ROOT / name).exists(), files):  # the working tree: a deleted file is gone
        target = to / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, target)
    # the top-level optimizers/ folder is installed as bsr_gym.optimizers (pyproject.toml): in the
    # copy, a link makes that name find the copy's folder, not the installed checkout's
    (to / "bsr_gym" / "optimizers").symlink_to(to / "optimizers", target_is_directory=True)


def run(mutant: Mutant, copy: Path) -> tuple[bool, float, str]:
    """(killed, seconds, what pytest said last) for one mutant applied to ``copy``."""
    path = copy / mutant.path
    original = path.read_text()
    if original.count(mutant.old) != 1:
        raise SystemExit(f"{mutant.name}: {mutant.old!r} is not in {mutant.path} exactly once; update the mutant")
    path.write_text(original.replace(mutant.old, mutant.new))
    env = {**os.environ, "PYTHONPATH": str(copy), "PYTHONDONTWRITEBYTECODE": "1"}
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *mutant.tests]
    if mutant.select:
        command += ["-k", mutant.select]
    started = time.perf_counter()
    out = subprocess.run(command, cwd=copy, env=env, capture_output=True, text=True)
    path.write_text(original)
    last = (out.stdout.strip().splitlines() or [""])[-1]
    if out.returncode == 5:
        raise SystemExit(f"{mutant.name}: no test selected by {mutant.tests} -k {mutant.select!r}")
    if out.returncode not in (0, 1):  # pytest itself failed (a test file missing, a usage error): nothing was tested
        raise SystemExit(f"{mutant.name}: pytest could not run {mutant.tests} (exit {out.returncode}): {last}")
    return out.returncode == 1, time.perf_counter() - started, last


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=[m.name for m in MUTANTS], default=None)
    args = parser.parse_args()
    chosen = [m for m in MUTANTS if args.only is None or m.name in args.only]
    survivors = []
    with tempfile.TemporaryDirectory(prefix="bsr-gym-mutants-") as folder:
        copy = Path(folder)
        copy_repository(copy)
        check = subprocess.run([sys.executable, "-c", "import bsr_gym.optimizers as o; print(o.__file__)"], cwd=copy,
                               env={**os.environ, "PYTHONPATH": str(copy)}, capture_output=True, text=True)
        if not check.stdout.startswith(str(copy)):
            raise SystemExit(f"the copy is not what Python imports ({check.stdout.strip()}); run from a plain venv")
        for mutant in chosen:
            killed, seconds, last = run(mutant, copy)
            print(f"{'killed  ' if killed else 'SURVIVED'} {mutant.name:28s} {seconds:6.1f} s  {last}", flush=True)
            if not killed:
                survivors.append(mutant.name)
    print(f"{len(chosen) - len(survivors)} of {len(chosen)} mutants killed" + (f"; survived: {', '.join(survivors)}"
                                                                                 if survivors else ""))
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
