"""RL against evolution at budgets where both learn: representation x optimizer, 2,000,000 steps a run.

    python studies/rl_vs_evolution/rl_study.py                      # the study: 3 figures x 9 methods x 3 seeds, resumable,
                                                     # then 5x the budget for the methods still rising, and the ablations
    python studies/rl_vs_evolution/rl_study.py --steps 20000 --seeds 1 --out runs/rl-study-smoke   # a smoke-sized run
    python studies/rl_vs_evolution/rl_study.py --report             # the table and the curves of what has finished
    python studies/rl_vs_evolution/rl_study.py --records studies/rl_vs_evolution/results   # the study's records (what the docs report)

The two questions the small comparison (studies/rl_vs_evolution/rl_vs_evolution.py) mixed are separated:
**representation** (a BSR controller, the whole motion in one vector; or a neural policy acting at
every 48 Hz control step of the per-step twin) by **optimizer** (evolution or gradient RL):

| | evolution | RL |
|---|---|---|
| BSR controller | ``cmaes`` on the one-step env; the paper's ``sphc``, ``shc``, ``sa`` | ``ppo`` on the one-step env (a learned search distribution over controllers) |
| neural policy | ``cmaes`` on the policy-search env, ``linear`` and ``mlp`` | ``ppo`` and ``sac`` acting per step on the twin |

Every run gets the same budget of simulation steps (an evaluation or episode ended by a fall costs
only the steps it simulated), seeds 0..N-1, one core, and a run folder under ``--out``. Time is
CPU seconds of the run (history's ``cpu``): on a shared machine the wall clock of a run also
counts every other job's work. Killed, it resumes exactly from its last checkpoint on the next
start: a search from its pickled state, PPO on the BSR vector by replaying its history into a new
agent (docs/runs.md), an agent on a twin from its saved agent, replay buffer, normalization
statistics and random states (optimizers/agents/per_step.py).

A run's floats depend on the BLAS kernels too: numpy's OpenBLAS picks them by CPU unless
``OPENBLAS_CORETYPE`` names them, kernels round dot products differently in the last bits, and a
search can make those another run. Each record says what it ran with (``numerics``: CPU, BLAS
kernels, torch's code path); those without it were made with OpenBLAS's SkylakeX kernels, its
own choice on a CPU with AVX-512, so ``OPENBLAS_CORETYPE=SkylakeX python studies/rl_vs_evolution/rl_study.py``
reproduces them bit for bit there, also on a machine that sets another kernel (README.md).

A finished run leaves a **record** (``--records``, default ``<out>/records``): one small JSON file
with what the report needs (the best-so-far curve at every improvement, which is the whole curve,
the replayable fitness, the wall and CPU seconds). The report reads only records, and a run whose record
exists is done: the records of the repository (``studies/rl_vs_evolution/results``) carry the study from one
machine to the next without the run folders (checkpoints, replay buffers).

More where a curve is still rising: a method whose best so far rose more than ``RISING`` (10 %) in
the second half of the budget runs again from the start at ``EXTEND`` (5) times it, in folders and
records of that budget, unless such a run would cost over ``EXTEND_CPU_HOURS``; the longer budget's
report lets the other methods stand in with their runs, marked (``--no-extend``: only the budget).

Ablations (``ABLATIONS``): a method again with other env keywords, on the figures named, each run at
the budget after the study's own and before SAC, and reported in a table of its own beside its
method, never in the verdicts. The first two: the neural policy's optimizers (PPO per step, CMA-ES's
linear policy) on twins whose commands follow the actions with the sensor BSR's lag, on Rex and Bob.

Hyperparameters of PPO and SAC on the twins: rl-baselines3-zoo's tuned PyBullet locomotion
settings (hyperparams/ppo.yml and sac.yml, ``AntBulletEnv-v0``: a quadruped in PyBullet, the
closest published task to these figures), with ``n_envs`` and normalization as there. The
searches keep their defaults (the paper's settings; CMA-ES pycma's).

Three files: this one runs the study; ``rl_study_methods.py`` says what it compares (figures, methods,
hyperparameters, budgets); ``rl_study_report.py`` reads the records and writes the report.
"""
from __future__ import annotations

import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from bsr_gym.optimizers.agents.agent_presets import sb3_keywords
from bsr_gym.cli.common import OneLineParser
from rl_study_methods import ABLATIONS, ENVS, EXTEND, METHODS, SEEDS, STEPS, folder_of, method_of, record_of, run_order
from rl_study_report import extended, report


def target(env_id: str, where: str) -> tuple[str, dict]:
    """(env id, env kwargs) a method runs on."""
    import bsr_gym
    import bsr_gym.envs

    if where == "one-step":
        return env_id, {}
    if where == "twin":
        return bsr_gym.control_twin(env_id), {}
    return bsr_gym.envs.policy_env(env_id), {"policy": where}


def recorded(folder: Path, where: str, path: Path, job: dict) -> None:
    """Write a finished run's record: the history rows where the best so far changed, and the last
    (the best-so-far curve exactly, a few hundred rows at most), its replayable fitness and, for a
    search, its best controller (``bsr-gym replay RECORD`` plays it; an agent's policy is in its folder)."""
    from bsr_gym import optimizers

    run_folder = optimizers.RunFolder(folder)
    history = optimizers.load_history(folder)
    if not len(history):  # a budget under one episode per env records none
        return
    best = history["best"]
    rows = np.flatnonzero(np.r_[True, best[1:] != best[:-1]])
    rows = np.union1d(rows, [len(history) - 1])
    columns = {name: history[name][rows].tolist() for name in ("index", "best", "elapsed", "steps", "cpu")}
    record = dict(job, evaluations=len(history), replayable=replayable(folder, where), numerics=numerics(),
                  history=columns)
    if where == "twin":  # an agent's policy acting deterministically at each checkpoint (optimizers/agents/per_step.py)
        record["policy"] = run_folder.evaluations()
    else:  # the motion itself, so the study's results can be watched and re-measured without its folders
        config = run_folder.config
        record["controller"] = {"env_id": config["env_id"], "env_kwargs": config.get("env_kwargs") or {},
                                "x": run_folder.best()["x"]}
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".part")
    partial.write_text(json.dumps(record, indent=1))
    os.replace(partial, path)  # a record is whole or absent, whenever the study is killed


def numerics() -> dict:
    """What a run's floats depend on besides its seed and the code: the CPU, the kernels numpy's
    OpenBLAS chose for it and torch's CPU code path. Other kernels round dot products differently
    in the last bits, and a search makes those another run: a record is reproduced bit for bit
    where ``OPENBLAS_CORETYPE`` names its kernels (on a CPU that has their instructions)."""
    import platform

    import threadpoolctl

    cpu = platform.processor()
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    blas = sorted({f"{lib['internal_api']} {lib.get('architecture') or ''}".strip()
                   for lib in threadpoolctl.threadpool_info() if lib["user_api"] == "blas"})
    found = {"cpu": cpu, "blas": blas}
    try:
        import torch

        found["torch"] = torch.backends.cpu.get_cpu_capability()
    except ImportError:
        pass
    return found


def run(job: tuple) -> str:
    """One run on one core: new, resumed after a kill, or skipped when its record exists."""
    from bsr_gym import optimizers

    env_id, label, seed, steps, out, records = job
    folder = folder_of(Path(out), env_id, label, seed)
    record = record_of(Path(records), env_id, label, seed, steps)
    if record.is_file():
        return str(record)
    (_, _, optimizer, where, hyperparameters), ablated = method_of(label)
    description = {"env_id": env_id, "method": label, "seed": seed, "steps_budget": steps}
    started = time.perf_counter()
    # one run's fault, or its record's, stops that run, not the study, and is said at once (the
    # pool hands results back in order, hours later); its folder stays resumable, and a finished
    # folder is recorded at the next start
    try:
        if not optimizers.RunFolder(folder).finished:
            run_on, env_kwargs = target(env_id, where)
            env_kwargs = {**env_kwargs, **ablated}
            result = optimizers.optimize(run_on, optimizer, steps=steps, seed=seed, workers=1, out=folder,
                                         resume=(folder / "config.json").exists(), env_kwargs=env_kwargs or None,
                                         checkpoint_every=100, **sb3_keywords(hyperparameters))
            print(f"{env_id} {label} seed {seed}: best {result.best_fitness:.3f} in "
                  f"{time.perf_counter() - started:.0f} s", flush=True)
        recorded(folder, where, record, description)
    except Exception as error:
        print(f"{env_id} {label} seed {seed}: FAILED after {time.perf_counter() - started:.0f} s: {error!r}",
              flush=True)
        return str(folder)
    return str(record)


def replayable(folder: Path, where: str) -> float:
    """A search's best controller (its best fitness, exactly), or a per-step agent's final policy
    acting deterministically for one episode (its best episode was a sample)."""
    from bsr_gym.optimizers import load_history
    from bsr_gym.optimizers.agents.twin_episodes import policy_return

    return policy_return(folder) if where == "twin" else float(load_history(folder)["best"][-1])


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=STEPS)
    parser.add_argument("--seeds", type=int, default=SEEDS)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs in parallel, one core each")
    parser.add_argument("--only", nargs="*", choices=sorted([*METHODS, *ABLATIONS]), default=[*METHODS, *ABLATIONS])
    parser.add_argument("--envs", nargs="*", choices=ENVS, default=list(ENVS))
    parser.add_argument("--out", default="runs/rl-study", help="the run folders (checkpoints)")
    parser.add_argument("--records", help="the finished runs' records and the report (default: <out>/records)")
    parser.add_argument("--report", action="store_true", help="only report what has finished")
    parser.add_argument("--no-extend", dest="extend", action="store_false",
                        help=f"only the budget: not the {EXTEND}x longer runs of the methods still rising at it")
    args = parser.parse_args()
    for name in ("steps", "seeds", "jobs"):
        if getattr(args, name) < 1:
            parser.exit(2, f"rl_study: --{name} must be 1 or more, got {getattr(args, name)}\n")
    out = Path(args.out)
    records = Path(args.records) if args.records else out / "records"
    for folder in (out, records):
        if folder.exists() and not folder.is_dir():
            parser.exit(2, f"rl_study: {folder} is a file, not a folder of runs or records\n")
    if args.report and not (records / f"steps-{args.steps}").is_dir():
        parser.exit(2, f"rl_study: no records of {args.steps:,}-step runs under {records} "
                       f"(is it the study's --records folder, e.g. studies/rl_vs_evolution/results?)\n")
    longer = args.steps * EXTEND
    if not args.report:
        # a whole table at seed 0 first (every cell of representation x optimizer), then the next seed;
        # SAC (hours a run) after every other run, so the other methods' seeds come in first
        jobs = [(env_id, label, seed, args.steps, str(out), str(records)) for label in args.only for seed in range(args.seeds)
                for env_id in args.envs if label in METHODS or env_id in ABLATIONS[label][2]]
        jobs.sort(key=lambda job: (job[1] == "mlp sac", job[2], run_order(job[1])))
        # the ablations (minutes a run) come with the longer runs, after the study's own and before SAC
        first = [job for job in jobs if job[1] != "mlp sac" and job[1] in METHODS]
        sac, ablations = [job for job in jobs if job[1] == "mlp sac"], [job for job in jobs if job[1] in ABLATIONS]
        started = time.perf_counter()
        with ProcessPoolExecutor(args.jobs) as pool:
            list(pool.map(run, first))
            # more where a curve is still rising: those methods again at EXTEND x the budget, in their own
            # folders, before SAC: runs of minutes are recorded before a SAC run (hours) needs its folder to last
            again = [(env_id, label, seed, longer, str(out / f"steps-{longer}"), str(records))
                     for label in args.only if label in METHODS for env_id in args.envs
                     if args.extend and extended(records, env_id, label, args.steps, args.seeds) for seed in range(args.seeds)]
            later = sorted(sac + again + ablations, key=lambda job: (job in sac, job[2], run_order(job[1])))
            list(pool.map(run, later))
        print(f"{len(jobs) + len(again)} runs in {time.perf_counter() - started:.0f} s")
    report(records, args.steps, args.seeds)
    if (records / f"steps-{longer}").is_dir():
        report(records, longer, args.seeds, base=args.steps)


if __name__ == "__main__":
    main()
