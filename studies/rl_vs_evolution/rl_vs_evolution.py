"""RL against evolution on the same characters, fitness and budget of simulation steps.

    python studies/rl_vs_evolution/rl_vs_evolution.py            # small budget: 40,000 steps per run, 2 seeds (~5 min)
    python studies/rl_vs_evolution/rl_vs_evolution.py --full     # 200,000 steps per run, 3 seeds (about half an hour on 2 cores)

Methods, on ``BSR/MrJelloJump-v0`` and ``BSR/RexWalk-v0``:
- searches on the one-step env (a whole controller per evaluation): ``sphc``, ``sa``, ``shc``,
  ``cmaes``, and ``ppo`` as a learned search distribution (``ppo (one-step)``);
- SB3 agents acting at every control step (48 Hz) of the per-step twin
  (``BSR/MrJelloJumpControl-v0``, ``BSR/RexWalkControl-v0``): ``ppo (per-step)``, ``sac (per-step)``.

Every run gets the same budget of simulation steps (an evaluation that ends early, by a fall,
costs only the steps it simulated) and writes a run folder under ``--out``. The twin's episode
return is the one-step env's fitness of the same motion, so one number compares them all.
Writes ``table.md`` (best fitness of any evaluation or episode, and what the run leaves to
replay: a search's best controller, a per-step agent's final deterministic policy; mean and
range over seeds; wall time; steps; evaluations or episodes) and ``learning_curves.png`` (best so far against
evaluation-equivalents: simulation steps / steps of one full evaluation).
"""
from __future__ import annotations

from bsr_gym.cli.common import OneLineParser
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ENVS = ("BSR/MrJelloJump-v0", "BSR/RexWalk-v0")
# label -> (optimizer, runs on the per-step twin)
METHODS = {
    "sphc": ("sphc", False), "sa": ("sa", False), "shc": ("shc", False), "cmaes": ("cmaes", False),
    "ppo (one-step)": ("ppo", False), "ppo (per-step)": ("ppo", True), "sac (per-step)": ("sac", True),
}


def folder_of(out: Path, env_id: str, label: str, seed: int) -> Path:
    return out / env_id.split("/")[1] / f"{label.replace(' ', '').replace('(', '-').replace(')', '')}-{seed}"


def run(job: tuple) -> dict:
    """One (env, method, seed) run on one core; skipped when its folder holds a finished run."""
    import bsr_gym
    from bsr_gym import optimizers
    env_id, label, seed, steps, out = job
    folder = folder_of(Path(out), env_id, label, seed)
    if not optimizers.RunFolder(folder).finished:
        optimizer, per_step = METHODS[label]
        started = time.perf_counter()
        result = optimizers.optimize(bsr_gym.control_twin(env_id) if per_step else env_id, optimizer, steps=steps,
                                     seed=seed, workers=1, out=folder, resume=(folder / "config.json").exists())
        (folder / "wall.json").write_text(json.dumps({"seconds": time.perf_counter() - started}))
        print(f"{env_id} {label} seed {seed}: best {result.best_fitness:.3f} in {time.perf_counter() - started:.0f} s",
              flush=True)
    return {"env_id": env_id, "label": label, "seed": seed, "folder": str(folder)}


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="200,000 steps per run and 3 seeds")
    parser.add_argument("--steps", type=int, help="simulation steps per run (default 40,000; 200,000 with --full)")
    parser.add_argument("--seeds", type=int, help="seeds per method (default 2; 3 with --full)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs in parallel, one core each")
    parser.add_argument("--out", default="runs/rl-vs-evolution")
    args = parser.parse_args()
    steps = args.steps or (200_000 if args.full else 40_000)
    seeds = args.seeds or (3 if args.full else 2)
    out = Path(args.out)
    jobs = [(env_id, label, seed, steps, str(out)) for env_id in ENVS for label in METHODS for seed in range(seeds)]
    started = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(run, jobs))
    print(f"{len(runs)} runs in {time.perf_counter() - started:.0f} s")
    report(runs, out, steps, seeds)


def replayable(folder: Path, env_id: str, label: str) -> float:
    """What the run leaves you to replay: a search's best controller (its best fitness, exactly),
    or a per-step agent's final policy acting deterministically (its best episode was a sample)."""
    from bsr_gym.optimizers import load_history
    from bsr_gym.optimizers.agents.twin_episodes import policy_return

    _, per_step = METHODS[label]
    return policy_return(folder) if per_step else float(load_history(folder)["best"][-1])


def report(runs: list[dict], out: Path, steps: int, seeds: int) -> None:
    import gymnasium as gym

    import bsr_gym  # noqa: F401
    from bsr_gym.optimizers import load_history, plots

    lines = [f"Budget: {steps:,} simulation steps per run, {seeds} seeds (fitness: mean, [min, max]). "
             "*Best episode*: the best fitness of any evaluation or episode of the run. *Replayable*: a "
             "search's best controller (the same number, exactly), or a per-step agent's final policy "
             "acting deterministically for one episode.", ""]
    for env_id in ENVS:
        env = gym.make(env_id)
        per_evaluation = env.unwrapped.n_steps
        env.close()
        lines += [f"### {env_id} (a full evaluation is {per_evaluation} steps)", "",
                  "| method | best episode | replayable | wall time (s) | simulation steps | evaluations / episodes |",
                  "|---|---|---|---|---|---|"]
        groups = {}
        for label in METHODS:
            folders = [Path(r["folder"]) for r in runs if r["env_id"] == env_id and r["label"] == label]
            histories = [load_history(f) for f in folders]
            groups[label] = histories
            best = np.array([h["best"][-1] for h in histories])
            kept = np.array([replayable(f, env_id, label) for f in folders])
            wall = np.mean([json.loads((f / "wall.json").read_text())["seconds"] for f in folders])
            lines.append(f"| {label} | {best.mean():.3f} [{best.min():.3f}, {best.max():.3f}] | "
                         f"{kept.mean():.3f} [{kept.min():.3f}, {kept.max():.3f}] | {wall:.0f} | "
                         f"{np.mean([h['steps'][-1] for h in histories]):,.0f} | {np.mean([len(h) for h in histories]):,.0f} |")
        lines.append("")
        plots.spread(groups, out / f"learning_curves_{env_id.split('/')[1]}.png",
                     title=f"{env_id}: {steps:,} simulation steps per run", per_evaluation=per_evaluation)
    (out / "table.md").write_text("\n".join(lines))
    print("\n".join(lines))
    print(f"written: {out / 'table.md'} and {out}/learning_curves_*.png")


if __name__ == "__main__":
    main()
