"""Rerun every search of the paper's results from scratch, then report and ship the best.

    python studies/paper_reproduction/reproduce.py                      # every search, then the report
    python studies/paper_reproduction/reproduce.py --only jello-jump    # one task
    python studies/paper_reproduction/reproduce.py --report             # no searching: report the run folders
    python studies/paper_reproduction/reproduce.py --ship               # also copy the winners into bsr_gym/pretrained
    python studies/paper_reproduction/reproduce.py --backend mujoco --ship   # the same searches on MuJoCo (names end in -mujoco)

Each task is searched once per optimizer (the paper's stochastic population hill climber,
``sphc``, and CMA-ES) with the same budget and seed. Runs are folders under ``--out`` and resume
after a kill. Every new best controller is logged (``improvements.jsonl``) so the report can
say after how many evaluations the first *acceptable* controller, one passing the task's motion
thresholds (:mod:`bsr_gym.metrics`), was found.

Rex's task is three searches in a row, each starting where the previous controllers left him.
Bob's sensor walk (``bob-sensor-seeded``) starts from a seed made of his walking time-based
controller (:mod:`bsr_gym.optimizers.seeding`); ``bob-sensor`` is the same search from scratch.
"""
from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

import bsr_gym  # noqa: F401  (registers the envs)
from bsr_gym import optimizers
from bsr_gym.cli.common import OneLineParser
@dataclass(frozen=True)
class Search:
    """One task of the reproduction: one or more segments searched one after another."""

    segments: tuple[str, ...]
    budget: int  # evaluations per segment
    env_kwargs: dict = field(default_factory=dict)
    seeded_from: str | None = None  # a shipped time-based controller imitated by the sensor search's x0
    hyperparameters: dict = field(default_factory=dict)  # optimizer name -> its hyperparameters


SEARCHES = {
    "jello-jump": Search(("BSR/MrJelloJump-v0",), 6000),
    "jello-tumble": Search(("BSR/MrJelloTumble-v0",), 10000),
    "jello-shuffle": Search(("BSR/MrJelloShuffle-v0",), 6000),
    "cujo-bound": Search(("BSR/CujoBound-v0",), 8000),
    "rex-walk-turn-walk": Search(("BSR/RexWalk-v0", "BSR/RexTurn-v0", "BSR/RexWalk-v0"), 3000),
    "bob-sensor": Search(("BSR/BobBiped-v0",), 30000),
    "bob-time": Search(("BSR/BobBiped-v0",), 30000, {"controller": "time"}),
    # x0 is one of sphc's initial controllers: 99 random ones beside it, not 999
    "bob-sensor-seeded": Search(("BSR/BobBiped-v0",), 30000, seeded_from="bob-biped-time",
                                hyperparameters={"sphc": {"initial": 100}}),
}
OPTIMIZERS = ("sphc", "cmaes")


class ImprovementLog:
    """Appends every new best (evaluation index, fitness, vector) to ``improvements.jsonl``."""

    def __init__(self, folder: Path) -> None:
        self.path, self.best = folder / "improvements.jsonl", -np.inf

    def __call__(self, optimizer, history) -> None:
        if optimizer.best_fitness > self.best:
            self.best = optimizer.best_fitness
            index = int(history["index"][np.argmax(history["fitness"])])
            with open(self.path, "a") as f:
                f.write(json.dumps({"index": index, "fitness": float(self.best), "x": optimizer.best_x.tolist()}) + "\n")


def read_improvements(folder: Path) -> list[dict]:
    """The logged improvements, one per evaluation index (a resumed run logs some twice)."""
    rows = {}
    for line in (folder / "improvements.jsonl").read_text().splitlines():
        row = json.loads(line)
        rows[row["index"]] = row
    return [rows[i] for i in sorted(rows)]


def shipped_name(name: str, backend: str) -> str:
    """A shipped controller's name on ``backend``: found on PyBullet, ``name``; elsewhere ``name-backend``."""
    return name if backend == "pybullet" else f"{name}-{backend}"


def engine_kwargs(backend: str) -> dict:
    return {} if backend == "pybullet" else {"backend": backend}


def sensor_seed(name: str, out: Path, backend: str = "pybullet") -> dict:
    """The seed of a seeded task, made once and kept in ``out/name/seed.json`` (it is deterministic);
    its teacher is the time-based controller found on the same engine."""
    from bsr_gym import pretrained
    from bsr_gym.optimizers.seeding import seed_from_time

    path = out / name / "seed.json"
    if not path.exists():
        search = SEARCHES[name]
        try:
            teacher = pretrained.load(shipped_name(search.seeded_from, backend))
            source, x, kwargs = teacher.name, teacher.x, teacher.env_kwargs
        except ValueError:  # not shipped (it failed a bar): the fittest controller its own task's searches found
            task = next(t for t, names in SHIPPED_AS.items() if search.seeded_from in names)
            found = [run_search(task, o, out, 1, 0, start=False, backend=backend)[0] for o in OPTIMIZERS]
            best = max(found, key=lambda segment: segment["fitness"])
            source, x, kwargs = best["folder"], np.array(best["x"], float), best["env_kwargs"]
        seed = seed_from_time(search.segments[0], x, {**search.env_kwargs, **kwargs})
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"from": source, **seed.as_dict()}, indent=1))
    return json.loads(path.read_text())


def run_search(name: str, optimizer: str, out: Path, workers: int, seed: int, start: bool = True,
               backend: str = "pybullet") -> list[dict]:
    """Search (or resume; with ``start=False`` only read) every segment of one task on ``backend``;
    one summary per segment."""
    search, prelude, summaries = SEARCHES[name], [], []
    hyperparameters = dict(search.hyperparameters.get(optimizer, {}))
    for segment, env_id in enumerate(search.segments):
        runs = optimizer if seed == 0 else f"{optimizer}-seed{seed}"  # further seeds beside the first
        folder = out / name / runs / f"{segment}-{env_id.split('/')[1]}"
        kwargs = {**search.env_kwargs, **engine_kwargs(backend),
                  **({"prelude": [x.tolist() for x in prelude]} if prelude else {})}
        finished = optimizers.RunFolder(folder).finished
        if not finished and not start:
            raise FileNotFoundError(f"{folder} holds no finished search")
        if not finished:
            resume = (folder / "checkpoint.pkl").exists()
            if not resume and folder.exists():
                shutil.rmtree(folder)  # killed before its first checkpoint: start it again
            if search.seeded_from:
                x0 = sensor_seed(name, out, backend)
                print(f"{name}: seeded from {x0['from']}: fitness {x0['fitness']:.4f} after "
                      f"{x0['evaluations']} evaluations, {x0['seconds']:.0f} s", flush=True)
                hyperparameters["x0"] = x0["x"]
            started = time.perf_counter()
            result = optimizers.optimize(env_id, optimizer, budget=search.budget, seed=seed + segment,
                                         workers=workers, env_kwargs=kwargs, out=folder, resume=resume,
                                         callback=ImprovementLog(folder), **hyperparameters)
            print(f"{name} {optimizer} segment {segment}: best {result.best_fitness:.4f} "
                  f"in {time.perf_counter() - started:.0f} s", flush=True)
        best = json.loads((folder / "best.json").read_text())
        summaries.append({"env_id": env_id, "env_kwargs": kwargs, "folder": str(folder), **best})
        prelude.append(np.array(best["x"], float))
    return summaries


# task -> shipped controller name per segment
SHIPPED_AS = {"jello-jump": ("jello-jump",), "jello-tumble": ("jello-tumble",), "jello-shuffle": ("jello-shuffle",),
              "cujo-bound": ("cujo-bound",), "rex-walk-turn-walk": ("rex-walk", "rex-turn", "rex-walk-again"),
              "bob-sensor-seeded": ("bob-biped",), "bob-time": ("bob-biped-time",)}


def first_passing(segment: dict, rows) -> dict | None:
    """The first of these logged improvements of a segment that passes every bar, or None."""
    from bsr_gym.metrics import motion_report

    return next((row for row in rows
                 if motion_report(segment["env_id"], np.array(row["x"]), segment["env_kwargs"]).passed), None)


def first_acceptable(segment: dict) -> tuple[int, float] | None:
    """(evaluations, seconds) until the first logged controller that passes its bars, or None."""
    folder = Path(segment["folder"])
    row = first_passing(segment, read_improvements(folder))
    return None if row is None else (row["index"] + 1, float(optimizers.load_history(folder)["elapsed"][row["index"]]))


def fittest_passing(segment: dict) -> dict | None:
    """The last (fittest) logged improvement that passes every bar, or None."""
    return first_passing(segment, reversed(read_improvements(Path(segment["folder"]))))


def report(out: Path, tasks: list[str], optimizer_names: list[str], seed: int, ship: bool,
           backend: str = "pybullet") -> None:
    """Motion metrics of every finished search, the table for README.md, GIFs, curves."""
    from bsr_gym import pretrained
    from bsr_gym.metrics import motion_report
    from bsr_gym.render import write_video
    from bsr_gym.optimizers import plots

    lines = ["| task | optimizer | segment | fitness | passes | evaluations to acceptable | wall time to acceptable "
             "| evaluations | wall time |", "|---|---|---|---|---|---|---|---|---|"]
    for name in tasks:
        chains = {}
        for optimizer in optimizer_names:
            try:
                chains[optimizer] = run_search(name, optimizer, out, 1, seed, start=False, backend=backend)
            except FileNotFoundError:
                continue  # not run (yet)
        if not chains:
            continue
        scored = {}
        for optimizer, segments in chains.items():
            reports = [motion_report(s["env_id"], np.array(s["x"]), s["env_kwargs"]) for s in segments]
            scored[optimizer] = (all(r.passed for r in reports), sum(r.fitness for r in reports), reports)
            print(f"{name} {optimizer}:")
            for segment, r in zip(segments, reports):
                history = optimizers.load_history(segment["folder"])
                acceptable = first_acceptable(segment)
                print(f"  {segment['env_id']} fitness {r.fitness:.4f}, {len(history)} evaluations, "
                      f"{history['elapsed'][-1]:.0f} s, passes: {r.passed}")
                print("\n".join(r.lines()))
                to_ok = f"{acceptable[0]:,} | {acceptable[1]:.0f} s" if acceptable else "- | -"
                lines.append(f"| {name} | {optimizer} | {segment['env_id']} | {r.fitness:.3f} | "
                             f"{'yes' if r.passed else 'no'} | {to_ok} | {len(history):,} | {history['elapsed'][-1]:.0f} s |")
        if len(search_segments := SEARCHES[name].segments) == 1:
            # a single controller whose fittest fails a bar (Bob turning 29 degrees for more steps)
            # is replaced by its fittest logged improvement that passes them all, when there is one
            for optimizer, segments in chains.items():
                passing = None if scored[optimizer][0] else fittest_passing(segments[0])
                if passing is not None:
                    segments[0] = {**segments[0], "x": passing["x"], "found_at": passing["index"]}
                    r = motion_report(search_segments[0], np.array(passing["x"]), segments[0]["env_kwargs"])
                    scored[optimizer] = (True, r.fitness, [r])
                    print(f"  {optimizer}: its fittest passing controller, found at evaluation {passing['index'] + 1}:"
                          f" fitness {r.fitness:.4f}")
        winner = max(scored, key=lambda o: scored[o][:2])
        print(f"{name}: winner {winner}")
        media = out / "media"
        media.mkdir(parents=True, exist_ok=True)
        for segment_index, segment in enumerate(chains[winner]):
            plots.best_so_far({o: chains[o][segment_index]["folder"] for o in chains},
                              media / f"{name}-{segment_index}.png", title=f"{name}: {segment['env_id']}")
        frames = []
        for segment in chains[winner]:
            env = gym.make(segment["env_id"], render_mode="rgb_array_list", **segment["env_kwargs"])
            env.reset(seed=0)
            env.step(np.array(segment["x"]))
            frames += env.render()
            env.close()
        write_video(frames, media / f"{name}.gif")
        if ship and name in SHIPPED_AS and not scored[winner][0]:
            print(f"{name}: not shipped, its winner fails a bar")
        elif ship and name in SHIPPED_AS:
            earlier = []  # env ids shipped before in this sequence: Rex's second walk is not RexWalk-v0's default
            for segment_index, (segment, shipped) in enumerate(zip(chains[winner], SHIPPED_AS[name])):
                r = scored[winner][2][segment_index]
                history = optimizers.load_history(segment["folder"])
                config = optimizers.RunFolder(segment["folder"]).config
                provenance = {"optimizer": winner, "seed": config["seed"], "budget": config["budget"],
                              "evaluations": len(history), "seconds": round(float(history["elapsed"][-1]), 1),
                              "found_at_evaluation": segment.get("found_at", int(np.argmax(history["fitness"]))) + 1,
                              "search": f"python studies/paper_reproduction/reproduce.py --only {name} --optimizers {winner}"
                                        + (f" --seed {seed}" if seed else "")
                                        + (f" --backend {backend}" if backend != "pybullet" else ""),
                              "segment": segment_index, "engine": backend}
                if SEARCHES[name].seeded_from:  # the search started from a seed: say which and what it cost
                    x0 = sensor_seed(name, out, backend)
                    provenance.update(seeded_from=x0["from"], seed_evaluations=x0["evaluations"],
                                      seed_seconds=x0["seconds"], seed_fitness=x0["fitness"])
                print("shipped", pretrained.save(shipped_name(shipped, backend), segment["env_id"], segment["env_kwargs"], np.array(segment["x"]),
                                                 r.fitness, provenance, r,
                                                 # an env's default is its own controller kind, first in a sequence
                                                 default=segment["env_id"] not in earlier and backend == "pybullet"
                                                 and "controller" not in segment["env_kwargs"]))
                earlier.append(segment["env_id"])
    (out / "report.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(SEARCHES), default=list(SEARCHES))
    parser.add_argument("--optimizers", nargs="*", default=list(OPTIMIZERS))
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--backend", choices=("pybullet", "mujoco"), default="pybullet",
                        help="the engine the searches run on (mujoco: the rod figures and their tasks)")
    parser.add_argument("--out", help="run folders (default runs/reproduce, runs/reproduce-mujoco on MuJoCo)")
    parser.add_argument("--report", action="store_true", help="only report the finished run folders")
    parser.add_argument("--ship", action="store_true", help="copy each task's winner into bsr_gym/pretrained")
    args = parser.parse_args()
    out = Path(args.out or ("runs/reproduce" if args.backend == "pybullet" else f"runs/reproduce-{args.backend}"))
    if not args.report:
        for name in args.only:
            for optimizer in args.optimizers:
                run_search(name, optimizer, out, args.workers, args.seed, backend=args.backend)
    report(out, args.only, args.optimizers, args.seed, args.ship, args.backend)


if __name__ == "__main__":
    main()
