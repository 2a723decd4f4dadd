"""Search gaits that keep going: curricula over the horizon and the scenario set, from today's walkers.

    python studies/robust_gaits/robust_gaits.py --only rex-time          # one task (resumes after a kill)
    python studies/robust_gaits/robust_gaits.py --report                 # held-out test of every finished task
    python studies/robust_gaits/robust_gaits.py --report --ship --media docs/img/robust   # ship those that pass

Each task is a list of stages. A stage is one search (a run folder under ``--out``) on the env
with a set of training scenarios (``bsr_gym.robustness.training_scenarios``: the nominal start
and random start pushes and pushes, never the held-out seed), starting from the best controller
of the stage before (the first from a shipped controller). A killed run resumes from its last
checkpoint; a stage killed before its first checkpoint starts again. The report plays every
task's final controller on the held-out flat and bumpy sets (``bsr_gym.robustness``).
"""
from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import bsr_gym  # noqa: F401  (registers the envs)
from bsr_gym import optimizers
from bsr_gym import pretrained
from bsr_gym.robustness import robustness_report, training_scenarios
from bsr_gym.cli.common import OneLineParser


@dataclass(frozen=True)
class Stage:
    horizon: float  # s
    n_scenarios: int
    optimizer: str
    budget: int
    hyperparameters: dict = field(default_factory=dict)
    seed: int = 1  # of the training scenarios (never bsr_gym.robustness.HELD_OUT_SEED)
    scenario_options: dict = field(default_factory=dict)  # training_scenarios keywords (push sizes, directions)


@dataclass(frozen=True)
class Task:
    env_id: str
    start_from: str | None  # a shipped controller, a .json vector (its path from studies/), or None: from scratch
    stages: tuple[Stage, ...]
    env_kwargs: dict = field(default_factory=dict)
    task_options: dict = field(default_factory=dict)
    # a shipped time-based controller: start_from is then a sensor seed imitating it (bsr_gym.optimizers.seeding)
    seeded_from: str | None = None
    seed_horizon: float = 10.0  # s of the time-based motion the seed imitates


BOB_FORWARD = {"start": (0.1, 0.3), "directions": (-20.0, 20.0), "pushes": 0}
BOB_WIDER = {"start": (0.05, 0.3), "directions": (-60.0, 60.0), "push": (0.05, 0.15)}
# A fall costs more than in the 4 s tasks: over 20 s a search must not trade survival for distance.
QUADRUPED = {"fall_penalty": 5.0}
BOB_LONG = {"side_weight": 0.5}
TASKS = {
    "rex-time": Task("BSR/RexWalk-v0", "rex-walk", (
        Stage(10.0, 4, "cmaes", 1200, {"sigma0": 0.1}),
        Stage(20.0, 6, "cmaes", 1500, {"sigma0": 0.05}, seed=2),
    ), task_options=QUADRUPED),
    "cujo-time": Task("BSR/CujoBound-v0", "cujo-bound", (
        Stage(10.0, 4, "cmaes", 1200, {"sigma0": 0.1}),
        Stage(20.0, 6, "cmaes", 1500, {"sigma0": 0.05}, seed=2),
    ), task_options={"fall_penalty": 5.0, "side_weight": 0.5}),
    # Bob falls within 2 s of any push but his own, so his curriculum widens the pushes too: first
    # on roughly forward at the start and none later, then +-60 degrees and small pushes, then the held-out kind
    "bob-sensor": Task("BSR/BobBiped-v0", "bob-biped", (
        Stage(6.0, 4, "shc", 3000, scenario_options=BOB_FORWARD),
        Stage(10.0, 6, "shc", 4000, seed=2, scenario_options=BOB_WIDER),
        Stage(20.0, 8, "shc", 4000, seed=3),
    )),
    # Bob from a copy of the state walker that walks through the held-out pushes under the 50 ms lag
    # (studies/bob_sensor_walker/bob_imitation.py, 24 rules: its students fall at 1.2-2.8 s), on held-out-like pushes
    "bob-imitated": Task("BSR/BobBiped-v0", "bob_sensor_walker/walkers/bob-imitation-seed-24-rules.json", (
        Stage(10.0, 8, "shc", 4000, seed=2),
        Stage(20.0, 8, "shc", 4000, seed=3),
    ), env_kwargs={"n_rules": 24}),
    # the same search from the copy whose 24 boxes answer affinely (bob_imitation.py --student affine:
    # its students fall at 1.2-3.8 s on the held-out set, the constant boxes' at 1.0-2.3 s)
    "bob-affine": Task("BSR/BobBiped-v0", "bob_sensor_walker/walkers/bob-affine-seed-24-rules.json", (
        Stage(10.0, 8, "shc", 4000, seed=2),
        Stage(20.0, 8, "shc", 4000, seed=3),
    ), env_kwargs={"n_rules": 24, "controller": "sensor-affine"}),
    "bob-time": Task("BSR/BobBiped-v0", "bob-biped-time", (
        Stage(6.0, 4, "cmaes", 3000, {"sigma0": 0.05}, scenario_options=BOB_FORWARD),
        Stage(10.0, 6, "cmaes", 4000, {"sigma0": 0.05}, seed=2, scenario_options=BOB_WIDER),
        Stage(20.0, 8, "cmaes", 4000, {"sigma0": 0.05}, seed=3),
    ), env_kwargs={"controller": "time"}),
    # Bob on MuJoCo, from the walkers found there (bob-biped-mujoco passes the paper's bars with room
    # where its time-based teacher did not): the same curricula, the claim tested on the second engine
    "bob-sensor-mujoco": Task("BSR/BobBiped-v0", "bob-biped-mujoco", (
        Stage(6.0, 4, "shc", 3000, scenario_options=BOB_FORWARD),
        Stage(10.0, 6, "shc", 4000, seed=2, scenario_options=BOB_WIDER),
        Stage(20.0, 8, "shc", 4000, seed=3),
    ), env_kwargs={"backend": "mujoco"}),
    "bob-time-mujoco": Task("BSR/BobBiped-v0", "bob-biped-time-mujoco", (
        Stage(6.0, 4, "cmaes", 3000, {"sigma0": 0.05}, scenario_options=BOB_FORWARD),
        Stage(10.0, 6, "cmaes", 4000, {"sigma0": 0.05}, seed=2, scenario_options=BOB_WIDER),
        Stage(20.0, 8, "cmaes", 4000, {"sigma0": 0.05}, seed=3),
    ), env_kwargs={"controller": "time", "backend": "mujoco"}),
    # the quadrupeds' sensor controllers, from sensor seeds of their robust time-based gaits, in the
    # time-based stages' curriculum: sensor against time-based on the same held-out tests
    "rex-sensor": Task("BSR/RexWalk-v0", None, (
        Stage(10.0, 4, "shc", 1200),
        Stage(20.0, 6, "shc", 1500, seed=2),
    ), env_kwargs={"controller": "sensor"}, task_options=QUADRUPED, seeded_from="rex-walk-robust"),
    "cujo-sensor": Task("BSR/CujoBound-v0", None, (
        Stage(10.0, 4, "shc", 1200),
        Stage(20.0, 6, "shc", 1500, seed=2),
    ), env_kwargs={"controller": "sensor"}, task_options={"fall_penalty": 5.0, "side_weight": 0.5},
        seeded_from="cujo-bound-robust"),
    # the robust quadrupeds on bumps: one more stage from each, on 2 cm blocks (the held-out bumpy
    # set's height, another seed's pattern) but for the nominal flat start
    "rex-time-bumpy": Task("BSR/RexWalk-v0", "rex-walk-robust", (
        Stage(20.0, 6, "cmaes", 1500, {"sigma0": 0.05}, seed=4, scenario_options={"bumps": 0.02}),
    ), task_options=QUADRUPED),
    "cujo-time-bumpy": Task("BSR/CujoBound-v0", "cujo-bound-robust", (
        Stage(20.0, 6, "cmaes", 1500, {"sigma0": 0.05}, seed=4, scenario_options={"bumps": 0.02}),
    ), task_options={"fall_penalty": 5.0, "side_weight": 0.5}),
    # Bob, first only his own start, the horizon lengthened (6, 10, 20 s), then the held-out kind of
    # pushes: can either kind walk on at all, before it walks through pushes? (sideways drift costs,
    # as the robust bars count it)
    "bob-sensor-long": Task("BSR/BobBiped-v0", "bob-biped", (
        Stage(6.0, 1, "shc", 1500),
        Stage(10.0, 1, "shc", 2500),
        Stage(20.0, 1, "shc", 3000),
        Stage(20.0, 6, "shc", 3000, seed=3, scenario_options=BOB_WIDER),
    ), task_options=BOB_LONG),
    "bob-time-long": Task("BSR/BobBiped-v0", "bob-biped-time", (
        Stage(6.0, 1, "cmaes", 1500, {"sigma0": 0.05}),
        Stage(10.0, 1, "cmaes", 2500, {"sigma0": 0.05}),
        Stage(20.0, 1, "cmaes", 3000, {"sigma0": 0.05}),
        Stage(20.0, 6, "cmaes", 3000, {"sigma0": 0.05}, seed=3, scenario_options=BOB_WIDER),
    ), env_kwargs={"controller": "time"}, task_options=BOB_LONG),
    # from scratch, with the mirrored controller (43 parameters): every gait it can play alternates legs
    "bob-symmetric": Task("BSR/BobBiped-v0", None, (
        Stage(6.0, 4, "cmaes", 20000, {"sigma0": 0.3}, scenario_options=BOB_FORWARD),
        Stage(10.0, 6, "cmaes", 6000, {"sigma0": 0.05}, seed=2, scenario_options=BOB_WIDER),
        Stage(20.0, 8, "cmaes", 6000, {"sigma0": 0.05}, seed=3),
    ), env_kwargs={"controller": "time-symmetric"}),
}


def stage_kwargs(task: Task, stage: Stage) -> dict:
    return {**task.env_kwargs, "task_options": dict(task.task_options),
            "scenarios": training_scenarios(stage.n_scenarios, stage.seed, horizon=stage.horizon, **stage.scenario_options)}


def start_vector(start_from: str) -> np.ndarray:
    """A shipped controller's vector, or that of a .json file (its ``x``), its path from studies/."""
    if start_from.endswith(".json"):
        return np.array(json.loads((Path(__file__).parents[1] / start_from).read_text())["x"], float)
    return pretrained.load(start_from).x


def run_task(name: str, out: Path, workers: int) -> Path:
    """Every stage of a task in turn (resuming the unfinished one); the last stage's folder."""
    task = TASKS[name]
    x0 = None if task.start_from is None else start_vector(task.start_from)
    if task.seeded_from is not None:
        x0 = sensor_seed(name, out)
    folder = None
    for index, stage in enumerate(task.stages):
        folder = out / name / f"{index}-{stage.horizon:g}s-{stage.n_scenarios}"
        if not optimizers.RunFolder(folder).finished:
            resume = (folder / "checkpoint.pkl").exists()
            if not resume and folder.exists():
                shutil.rmtree(folder)  # killed before its first checkpoint: start it again
            started = time.perf_counter()
            result = optimizers.optimize(task.env_id, stage.optimizer, budget=stage.budget, seed=index, workers=workers,
                                         env_kwargs=stage_kwargs(task, stage), out=folder, resume=resume,
                                         checkpoint_every=100, **({} if x0 is None else {"x0": x0.tolist()}),
                                         **stage.hyperparameters)
            print(f"{name} stage {index}: best {result.best_fitness:.4f} in {time.perf_counter() - started:.0f} s",
                  flush=True)
        x0 = np.array(json.loads((folder / "best.json").read_text())["x"], float)
    return folder


def sensor_seed(name: str, out: Path) -> np.ndarray:
    """The sensor seed of a seeded task, made once and kept in ``out/name/seed.json`` (deterministic):
    the time-based gait's first ``seed_horizon`` seconds imitated by sensor rules."""
    from bsr_gym.optimizers.seeding import seed_from_time

    task, path = TASKS[name], out / name / "seed.json"
    if not path.exists():
        started = time.perf_counter()
        teacher = pretrained.load(task.seeded_from)
        kwargs = {**task.env_kwargs, "horizon": task.seed_horizon, "task_options": dict(task.task_options)}
        seed = seed_from_time(task.env_id, teacher.x, kwargs, max_evaluations=600)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"from": teacher.name, **seed.as_dict()}, indent=1))
        print(f"{name}: sensor seed from {teacher.name}: fitness {seed.fitness:.4f} on {task.seed_horizon:g} s "
              f"in {time.perf_counter() - started:.0f} s", flush=True)
    return np.array(json.loads(path.read_text())["x"], float)


SHIPPED_AS = {"rex-time": "rex-walk-robust", "cujo-time": "cujo-bound-robust", "bob-sensor": "bob-biped-robust",
              "bob-time": "bob-biped-time-robust", "bob-symmetric": "bob-biped-symmetric-robust",
              "rex-sensor": "rex-walk-sensor-robust", "cujo-sensor": "cujo-bound-sensor-robust",
              "bob-sensor-mujoco": "bob-biped-mujoco-robust", "bob-time-mujoco": "bob-biped-time-mujoco-robust",
              "rex-time-bumpy": "rex-walk-bumpy-robust",
              "bob-sensor-long": "bob-biped-long-robust", "bob-time-long": "bob-biped-time-long-robust",
              "cujo-time-bumpy": "cujo-bound-bumpy-robust", "bob-imitated": "bob-biped-imitated-robust",
              "bob-affine": "bob-biped-affine-robust"}


def stage_folders(out: Path, name: str) -> list[Path]:
    return [out / name / f"{i}-{s.horizon:g}s-{s.n_scenarios}" for i, s in enumerate(TASKS[name].stages)]


def report(out: Path, names: list[str], ship: bool, media: Path | None) -> None:
    """Each finished task's final controller: the robust bars (20 s from the nominal start, the
    held-out flat set), both held-out sets, and with ``ship`` a shipped controller if it passes."""
    from bsr_gym.metrics import motion_report

    for name in names:
        task, folders = TASKS[name], stage_folders(out, name)
        if not all(optimizers.RunFolder(f).finished for f in folders):
            print(f"{name}: not finished")
            continue
        x = np.array(json.loads((folders[-1] / "best.json").read_text())["x"], float)
        kwargs = {**task.env_kwargs, "horizon": 20.0}
        checked = motion_report(task.env_id, x, kwargs, bars="robust")
        print(f"{name}: fitness {checked.fitness:.4f} on the nominal 20 s; passes the robust bars: {checked.passed}")
        print("\n".join(checked.lines()))
        for set_name in ("flat", "bumpy"):
            print(f"  held-out {set_name}: " + robustness_report(task.env_id, x, task.env_kwargs, set_name).lines()[-1])
        if media is not None:
            write_survived_push(task.env_id, x, task.env_kwargs, media / f"{SHIPPED_AS[name]}.gif")
        if ship and checked.passed:
            histories = [optimizers.load_history(f) for f in folders]
            provenance = {"optimizer": "+".join(s.optimizer for s in task.stages), "seed": 0,
                          "budget": sum(s.budget for s in task.stages), "evaluations": sum(len(h) for h in histories),
                          "seconds": round(sum(float(h["elapsed"][-1]) for h in histories), 1),
                          "start_from": task.start_from, "seeded_from": task.seeded_from,
                          "search": f"python studies/robust_gaits/robust_gaits.py --only {name}",
                          "stages": [{"horizon": s.horizon, "scenarios": s.n_scenarios, "scenario_seed": s.seed,
                                      "optimizer": s.optimizer, "evaluations": len(h), **s.scenario_options}
                                     for s, h in zip(task.stages, histories)]}
            print("shipped", pretrained.save(SHIPPED_AS[name], task.env_id, kwargs, x, checked.fitness, provenance,
                                             checked, default=False, bars="robust"))


def write_survived_push(env_id: str, x: np.ndarray, env_kwargs: dict, path: Path) -> None:
    """A GIF of the held-out flat scenario with the earliest push that the controller survives,
    from the start to 4 s after the push."""
    import dataclasses

    import gymnasium as gym

    from bsr_gym.render import write_video
    from bsr_gym.robustness import held_out

    report = robustness_report(env_id, x, env_kwargs, "flat")
    survived = [s for s, r in zip(held_out("flat"), report.results) if r.survived]
    if not survived:
        print(f"  no held-out push survived: no GIF for {path.name}")
        return
    scenario = min(survived, key=lambda s: s.pushes[0].time)
    shown = dataclasses.replace(scenario, horizon=scenario.pushes[0].time + 4.0)
    env = gym.make(env_id, render_mode="rgb_array_list", scenarios=[shown], **env_kwargs)
    env.reset(seed=0)
    env.step(x)
    print(f"  {scenario.name} (push at {scenario.pushes[0].time:.1f} s): {write_video(env.render(), path)}")
    env.close()


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(TASKS), default=list(TASKS))
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", default="runs/robust")
    parser.add_argument("--report", action="store_true", help="only report the finished tasks")
    parser.add_argument("--ship", action="store_true", help="ship each final controller that passes the robust bars")
    parser.add_argument("--media", default=None, help="a folder for a GIF of a survived held-out push per task")
    args = parser.parse_args()
    out = Path(args.out)
    if args.workers < 1:
        parser.exit(2, f"robust_gaits: --workers must be 1 or more, got {args.workers}\n")
    if out.exists() and not out.is_dir():
        parser.exit(2, f"robust_gaits: --out {out} is a file, not a folder of run folders\n")
    if not args.report:
        for name in args.only:
            run_task(name, out, args.workers)
    report(out, args.only, args.ship, Path(args.media) if args.media else None)


if __name__ == "__main__":
    main()
