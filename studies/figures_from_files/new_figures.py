"""Figures from files: URDF robots walk and the worm crawls, found by the suite's searches.

    python studies/figures_from_files/new_figures.py --only a1-walk            # one search (resumes after a kill)
    python studies/figures_from_files/new_figures.py --report                  # bars of every finished search
    python studies/figures_from_files/new_figures.py --report --ship --media docs/img/characters   # ship those that pass
    python studies/figures_from_files/new_figures.py --backend mujoco --only a1-walk laikago-walk mini_cheetah-walk --ship
                                                             # the robots' searches on MuJoCo (names end in -mujoco)

Each search is a run folder under ``--out`` (the same as ``bsr-gym train ENV --optimizer NAME
--budget N --seed 0 --workers 1 --out runs/NAME``, so a search started from the command line is
picked up; on ``--backend mujoco`` the folders are under ``--out``/mujoco). The robots are the URDFs that ship in pybullet_data, made characters by the files
in bsr_gym/characters/data; the worm is bsr_gym/characters/data/worm.json, the paper's "more
complex" mass-spring character. The report answers the paper's open question for the worm:
which of the searches that work for Mr. Jello still work, and after how many evaluations.
"""
from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import bsr_gym  # noqa: F401  (registers the envs)
from bsr_gym import optimizers, pretrained
from bsr_gym.cli.common import OneLineParser


@dataclass(frozen=True)
class Search:
    env_id: str
    optimizer: str
    budget: int
    ships_as: str | None  # the shipped controller's name, if it passes (the first passing search of an env)


SEARCHES = {
    "a1-walk": Search("BSR/A1Walk-v0", "cmaes", 3000, "a1-walk"),
    "laikago-walk": Search("BSR/LaikagoWalk-v0", "cmaes", 3000, "laikago-walk"),
    "mini_cheetah-walk": Search("BSR/MiniCheetahWalk-v0", "cmaes", 3000, "mini-cheetah-walk"),
    "worm-sphc": Search("BSR/WormCrawl-v0", "sphc", 3000, "worm-crawl"),
    "worm-cmaes": Search("BSR/WormCrawl-v0", "cmaes", 3000, "worm-crawl"),
}


def engine_kwargs(backend: str) -> dict:
    return {} if backend == "pybullet" else {"backend": backend}


def folder_of(out: Path, name: str, seed: int) -> Path:
    return out / (name if seed == 0 else f"{name}-seed{seed}")


def run(name: str, out: Path, backend: str = "pybullet", seed: int = 0) -> None:
    search, folder = SEARCHES[name], folder_of(out, name, seed)
    if optimizers.RunFolder(folder).finished:
        return
    resume = (folder / "checkpoint.pkl").exists()
    if not resume and folder.exists():
        shutil.rmtree(folder)  # killed before its first checkpoint: start again
    result = optimizers.optimize(search.env_id, search.optimizer, budget=search.budget, seed=seed, workers=1, out=folder,
                                 resume=resume, env_kwargs=engine_kwargs(backend) or None)
    print(f"{name}: best {result.best_fitness:.4f} after {len(result.history)} evaluations", flush=True)


def first_reaching(history: np.ndarray, value: float) -> int | None:
    """Evaluations until the best fitness so far first reached ``value`` (None: never)."""
    hits = np.flatnonzero(history["best"] >= value)
    return int(hits[0]) + 1 if hits.size else None


def report(out: Path, names: list[str], ship: bool, media: Path | None, backend: str = "pybullet",
           seed: int = 0) -> None:
    from bsr_gym.metrics import bars_of, motion_report

    shipped: set[str] = set()
    for name in names:
        search, folder = SEARCHES[name], folder_of(out, name, seed)
        if not optimizers.RunFolder(folder).finished:
            print(f"{name}: not finished")
            continue
        history = optimizers.load_history(folder)
        x = np.array(json.loads((folder / "best.json").read_text())["x"], float)
        kwargs = engine_kwargs(backend)
        checked = motion_report(search.env_id, x, kwargs)
        # the distance bar in metres (body lengths of this figure): how soon the search's fitness reached it
        # (fitness <= forward distance on walk and crawl, so this is when the distance bar was surely met)
        distance_bar = next(value for says, _, _, value in checked.checks)
        reached = first_reaching(history, distance_bar)
        print(f"{name}: fitness {checked.fitness:.4f} after {len(history)} evaluations ({history['elapsed'][-1]:.0f} s); "
              f"bars passed: {checked.passed}; the search's fitness first >= the distance bar {distance_bar:.3f} after "
              f"{reached if reached is not None else 'no'} evaluations")
        print("\n".join(checked.lines()))
        ships_as = search.ships_as if backend == "pybullet" else f"{search.ships_as}-{backend}"
        if search.ships_as is None or not checked.passed or ships_as in shipped:
            continue
        shipped.add(ships_as)
        if media is not None:
            write_gif(search.env_id, x, media / f"{ships_as}.gif", kwargs)
        if ship:
            provenance = {"optimizer": search.optimizer, "seed": seed, "budget": search.budget,
                          "evaluations": len(history), "seconds": round(float(history["elapsed"][-1]), 1),
                          "evaluations_to_bar": reached, "engine": backend,
                          "search": f"python studies/figures_from_files/new_figures.py --only {name}"
                                    + (f" --backend {backend}" if backend != "pybullet" else "")
                                    + (f" --seed {seed}" if seed else "")}
            assert [b.says for b in bars_of(search.env_id)] == [c[0] for c in checked.checks]
            print("shipped", pretrained.save(ships_as, search.env_id, kwargs, x, checked.fitness, provenance, checked,
                                             default=backend == "pybullet"))


def write_gif(env_id: str, x: np.ndarray, path: Path, env_kwargs: dict | None = None) -> None:
    import gymnasium as gym

    from bsr_gym.render import write_video

    env = gym.make(env_id, render_mode="rgb_array_list", **(env_kwargs or {}))
    env.reset(seed=0)
    env.step(x)
    path.parent.mkdir(parents=True, exist_ok=True)
    print(f"  {write_video(env.render(), path)}")
    env.close()


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(SEARCHES), default=list(SEARCHES))
    parser.add_argument("--backend", choices=("pybullet", "mujoco"), default="pybullet",
                        help="the engine the searches run on (mujoco: the robots, not the worm)")
    parser.add_argument("--seed", type=int, default=0, help="the searches' seed (folders NAME-seedK beside seed 0's)")
    parser.add_argument("--out", default="runs")
    parser.add_argument("--report", action="store_true", help="only report the finished searches")
    parser.add_argument("--ship", action="store_true", help="ship the first passing controller of each env")
    parser.add_argument("--media", default=None, help="a folder for a GIF of each shipped motion")
    args = parser.parse_args()
    out = Path(args.out) if args.backend == "pybullet" else Path(args.out) / args.backend
    if not args.report:
        for name in args.only:
            run(name, out, args.backend, args.seed)
    report(out, args.only, args.ship, Path(args.media) if args.media else None, args.backend, args.seed)


if __name__ == "__main__":
    main()
