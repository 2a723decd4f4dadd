"""Does a per-step agent that trains under pushes keep going under pushes it never saw?

    python studies/rl_vs_evolution/robust_agents.py --jobs 2             # train (resumes after a kill), then report
    python studies/rl_vs_evolution/robust_agents.py --steps 20000 --seeds 1 --out /tmp/robust-agents   # a smoke run
    python studies/rl_vs_evolution/robust_agents.py --report             # only the held-out test of finished runs

PPO with the rl study's hyperparameters (rl-baselines3-zoo's for AntBulletEnv-v0,
studies/rl_vs_evolution/rl_study_methods.py) learns Rex's walk on his twin, through the BSR controllers' lag
(``command_tau=0.05``: per-step RL on Rex diverges without it, README.md), in two
arms that differ only in what the episodes are: ``unpushed`` plays the nominal start alone, and
``pushed`` draws each episode from training scenarios (``bsr_gym.robustness.training_scenarios``:
the nominal start, random start pushes and a push during the motion, never the held-out seed).
Both last 10 s and count a fall as the robust gaits' searches do (``fall_penalty=5``,
studies/robust_gaits/robust_gaits.py). Each run is a run folder under ``--out`` that resumes after a kill.
The report plays each final policy, deterministically, on the held-out flat and bumpy sets
(24 scenarios of 20 s each, ``bsr-gym robustness RUN``) and counts the scenarios it survived.
"""
from __future__ import annotations

from bsr_gym.cli.common import OneLineParser
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rl_study_methods import LAG

TWIN = "BSR/RexWalkControl-v0"
STEPS = 10_000_000
SEEDS = 2
HORIZON = 10.0  # s, as the robust gaits' first stage
TASK_OPTIONS = {"fall_penalty": 5.0}  # studies/robust_gaits/robust_gaits.py's QUADRUPED


def arms() -> dict[str, list[dict]]:
    """Arm name -> its training scenarios."""
    from bsr_gym.robustness import training_scenarios
    from bsr_gym.scenarios import Scenario

    return {"unpushed": [Scenario(horizon=HORIZON, name="nominal").as_dict()],
            "pushed": training_scenarios(8, 1, horizon=HORIZON)}


def train(arm: str, seed: int, steps: int, out: Path) -> Path:
    """One arm's run on one core: new, resumed after a kill, or left as it is when finished."""
    from bsr_gym import optimizers

    from bsr_gym.optimizers.agents.agent_presets import zoo_hyperparameters

    folder, scenarios = out / f"{arm}-{seed}", arms()[arm]
    if not optimizers.RunFolder(folder).finished:
        started = time.perf_counter()
        result = optimizers.optimize(
            TWIN, "ppo", steps=steps, seed=seed, out=folder, resume=(folder / "config.json").exists(),
            env_kwargs={**LAG, "task_options": TASK_OPTIONS, "scenarios": scenarios}, checkpoint_every=100,
            **zoo_hyperparameters("ppo"))
        print(f"{arm} seed {seed}: best episode {result.best_fitness:.3f} in {time.perf_counter() - started:.0f} s",
              flush=True)
    return folder


def row(folder: Path) -> str:
    """One run's line of the report: its final policy on the held-out sets, or that it is not finished."""
    from bsr_gym import optimizers
    from bsr_gym.optimizers.agents.twin_episodes import policy_return
    from bsr_gym.robustness import agent_robustness_report

    if not optimizers.RunFolder(folder).finished:
        return f"{folder.name:14} not finished"
    cells = []
    for set_name in ("flat", "bumpy"):
        results = agent_robustness_report(folder, set_name).results
        cells += [f"{sum(r.survived for r in results)} of {len(results)}",
                  f"{np.median([r.forward for r in results]):.2f} m"]
    return (f"{folder.name:14} {policy_return(folder):15.3f} {cells[0]:>15} {cells[1]:>15} {cells[2]:>16} "
            f"{cells[3]:>15}")


def report(folders: list[Path], pool: ProcessPoolExecutor) -> None:
    """Each finished run's final policy on the held-out sets: scenarios survived, and where it went."""
    print(f"{'run':14} {'training figure':>15} {'flat: survived':>15} {'forward median':>15} "
          f"{'bumpy: survived':>16} {'forward median':>15}")
    for line in pool.map(row, folders):
        print(line, flush=True)


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=STEPS, help="simulation steps a run")
    parser.add_argument("--seeds", type=int, default=SEEDS)
    parser.add_argument("--out", default="runs/robust-agents", help="the run folders (checkpoints)")
    parser.add_argument("--jobs", type=int, default=1, help="runs in parallel, one core each")
    parser.add_argument("--report", action="store_true", help="only report the finished runs")
    args = parser.parse_args()
    if min(args.steps, args.seeds, args.jobs) < 1:
        parser.exit(2, f"robust_agents: --steps, --seeds and --jobs must be positive, got {args.steps}, "
                       f"{args.seeds} and {args.jobs}\n")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        parser.exit(2, f"robust_agents: --out {out} is a file; give a folder for the run folders\n")
    jobs = [(arm, seed) for seed in range(args.seeds) for arm in arms()]
    with ProcessPoolExecutor(min(args.jobs, len(jobs), os.cpu_count() or 1)) as pool:
        if not args.report:
            list(pool.map(train, *zip(*jobs), [args.steps] * len(jobs), [out] * len(jobs)))
        report([out / f"{arm}-{seed}" for arm, seed in jobs], pool)


if __name__ == "__main__":
    main()
