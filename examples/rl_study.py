"""RL against evolution at budgets where both learn: representation x optimizer, 2,000,000 steps a run.

    python examples/rl_study.py                      # the study: 3 figures x 9 methods x 3 seeds, resumable,
                                                     # then 5x the budget for the methods still rising
    python examples/rl_study.py --steps 20000 --seeds 1 --out runs/rl-study-smoke   # a smoke-sized run
    python examples/rl_study.py --report             # the table and the curves of what has finished
    python examples/rl_study.py --records docs/rl_study_results   # the study's records (what the docs report)

The two questions the small comparison (examples/rl_vs_evolution.py) mixed are separated:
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
statistics and random states (optimizers/per_step.py).

A finished run leaves a **record** (``--records``, default ``<out>/records``): one small JSON file
with what the report needs (the best-so-far curve at every improvement, which is the whole curve,
the replayable fitness, the wall and CPU seconds). The report reads only records, and a run whose record
exists is done: the records of the repository (``docs/rl_study_results``) carry the study from one
machine or session to the next without the run folders (checkpoints, replay buffers).

More where a curve is still rising: a method whose best so far rose more than ``RISING`` (10 %) in
the second half of the budget runs again from the start at ``EXTEND`` (5) times it, in folders and
records of that budget, unless such a run would cost over ``EXTEND_CPU_HOURS``; the longer budget's
report lets the other methods stand in with their runs, marked (``--no-extend``: only the budget).

Hyperparameters of PPO and SAC on the twins: rl-baselines3-zoo's tuned PyBullet locomotion
settings (hyperparams/ppo.yml and sac.yml, ``AntBulletEnv-v0``: a quadruped in PyBullet, the
closest published task to these figures), with ``n_envs`` and normalization as there. The
searches keep their defaults (the paper's settings; CMA-ES pycma's).
"""
from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ENVS = ("BSR/RexWalk-v0", "BSR/MrJelloJump-v0", "BSR/BobBiped-v0")
STEPS = 2_000_000
SEEDS = 3

# rl-baselines3-zoo, hyperparams/ppo.yml, AntBulletEnv-v0 (<<: *pybullet-defaults, log_std_init=-1)
ZOO_PPO = {"normalize": True, "n_envs": 16, "batch_size": 128, "n_steps": 512, "gamma": 0.99, "gae_lambda": 0.9,
           "n_epochs": 20, "ent_coef": 0.0, "sde_sample_freq": 4, "max_grad_norm": 0.5, "vf_coef": 0.5,
           "learning_rate": 3e-5, "use_sde": True, "clip_range": 0.4,
           "policy_kwargs": {"log_std_init": -1, "ortho_init": False, "activation_fn": "relu",
                             "net_arch": {"pi": [256, 256], "vf": [256, 256]}}}
# rl-baselines3-zoo, hyperparams/sac.yml, AntBulletEnv-v0 (<<: *pybullet-defaults)
ZOO_SAC = {"learning_rate": 7.3e-4, "buffer_size": 300_000, "batch_size": 256, "ent_coef": "auto", "gamma": 0.98,
           "tau": 0.02, "train_freq": 8, "gradient_steps": 8, "learning_starts": 10_000, "use_sde": True,
           "policy_kwargs": {"log_std_init": -3, "net_arch": [400, 300]}}

# label -> (representation, optimizer family, optimizer, where it runs, hyperparameters)
METHODS = {
    "BSR cmaes": ("BSR", "evolution", "cmaes", "one-step", {}),
    "BSR sphc": ("BSR", "evolution", "sphc", "one-step", {}),
    "BSR shc": ("BSR", "evolution", "shc", "one-step", {}),
    "BSR sa": ("BSR", "evolution", "sa", "one-step", {}),
    "BSR ppo": ("BSR", "RL", "ppo", "one-step", {}),
    "linear cmaes": ("neural", "evolution", "cmaes", "linear", {}),
    "mlp cmaes": ("neural", "evolution", "cmaes", "mlp", {}),
    "mlp ppo": ("neural", "RL", "ppo", "twin", ZOO_PPO),
    "mlp sac": ("neural", "RL", "sac", "twin", ZOO_SAC),
}


RUN_ORDER = ("BSR cmaes", "mlp cmaes", "mlp ppo", "BSR ppo", "linear cmaes", "BSR sphc", "BSR shc", "BSR sa", "mlp sac")
assert sorted(RUN_ORDER) == sorted(METHODS)


def made(hyperparameters: dict) -> dict:
    """The zoo's settings as SB3 takes them (the activation named, as JSON keeps it, becomes the class)."""
    import torch

    settings = json.loads(json.dumps(hyperparameters))
    kwargs = settings.get("policy_kwargs", {})
    if kwargs.get("activation_fn") == "relu":
        kwargs["activation_fn"] = torch.nn.ReLU
    return settings


def target(env_id: str, where: str) -> tuple[str, dict]:
    """(env id, env kwargs) a method runs on."""
    import bsr_gym
    import bsr_gym.envs

    if where == "one-step":
        return env_id, {}
    if where == "twin":
        return bsr_gym.control_twin(env_id), {}
    return bsr_gym.envs.policy_env(env_id), {"policy": where}


def folder_of(out: Path, env_id: str, label: str, seed: int) -> Path:
    return out / env_id.split("/")[1] / f"{label.replace(' ', '-')}-{seed}"


def record_of(records: Path, env_id: str, label: str, seed: int, steps: int) -> Path:
    """Where a run's record is: by budget, so a smoke-sized run never stands for a full one."""
    return records / f"steps-{steps}" / env_id.split("/")[1] / f"{label.replace(' ', '-')}-{seed}.json"


def recorded(folder: Path, where: str, path: Path, job: dict) -> None:
    """Write a finished run's record: the history rows where the best so far changed, and the last
    (the best-so-far curve exactly, a few hundred rows at most), and its replayable fitness."""
    from bsr_gym import optimizers

    history = optimizers.load_history(folder)
    if not len(history):  # a budget under one episode per env records none
        return
    best = history["best"]
    rows = np.flatnonzero(np.r_[True, best[1:] != best[:-1]])
    rows = np.union1d(rows, [len(history) - 1])
    columns = {name: history[name][rows].tolist() for name in ("index", "best", "elapsed", "steps", "cpu")}
    record = dict(job, evaluations=len(history), replayable=replayable(folder, where), history=columns)
    if where == "twin":  # an agent's policy acting deterministically at each checkpoint (optimizers/per_step.py)
        record["policy"] = optimizers.RunFolder(folder).evaluations()
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".part")
    partial.write_text(json.dumps(record, indent=1))
    os.replace(partial, path)  # a record is whole or absent, whenever the study is killed


def history_of(record: dict) -> np.ndarray:
    """A record's curve as the structured history the plots take."""
    columns = record["history"]
    names = dict.fromkeys((*columns, "cpu"))
    history = np.full(len(columns["best"]), np.nan, dtype=[(name, float) for name in names])
    for name, values in columns.items():  # a record from before the cpu column: cpu nan
        history[name] = values
    return history


def policy_curve(record: dict, label: str) -> np.ndarray | None:
    """The return of the policy a run would leave, against its steps, as a history whose ``best``
    is that return: a search's best controller so far (its best so far), an agent's current
    policy acting deterministically (None for an agent's record from before these were kept)."""
    if METHODS[label][3] != "twin":
        return history_of(record)
    policy = record.get("policy") or {}
    if not policy.get("return"):
        return None
    return history_of({"history": {"index": policy["episodes"], "best": policy["return"], "elapsed": policy["elapsed"],
                                   "steps": policy["steps"], "cpu": policy["cpu"]}})


def run(job: tuple) -> str:
    """One run on one core: new, resumed after a kill, or skipped when its record exists."""
    from bsr_gym import optimizers

    env_id, label, seed, steps, out, records = job
    folder = folder_of(Path(out), env_id, label, seed)
    record = record_of(Path(records), env_id, label, seed, steps)
    if record.is_file():
        return str(record)
    _, _, optimizer, where, hyperparameters = METHODS[label]
    description = {"env_id": env_id, "method": label, "seed": seed, "steps_budget": steps}
    started = time.perf_counter()
    # one run's fault, or its record's, stops that run, not the study, and is said at once (the
    # pool hands results back in order, hours later); its folder stays resumable, and a finished
    # folder is recorded at the next start
    try:
        if not optimizers.RunFolder(folder).finished:
            run_on, env_kwargs = target(env_id, where)
            result = optimizers.optimize(run_on, optimizer, steps=steps, seed=seed, workers=1, out=folder,
                                         resume=(folder / "config.json").exists(), env_kwargs=env_kwargs or None,
                                         checkpoint_every=100, **made(hyperparameters))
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
    from bsr_gym.optimizers.twin_episodes import policy_return

    return policy_return(folder) if where == "twin" else float(load_history(folder)["best"][-1])


BUDGETS = (100_000, 200_000, 500_000, 1_000_000, 2_000_000, 5_000_000, 10_000_000)  # where the report asks who leads
RISING = 0.1  # a method whose best so far rose more than this share in the budget's second half is still learning
EXTEND = 5  # a method still rising at the budget runs again, from the start, at 5x it (its own run folders)
EXTEND_CPU_HOURS = 2.0  # unless such a run would cost more than this (SAC: about 16 CPU hours at 10,000,000 steps)


def best_at(history: np.ndarray, budget: int) -> float:
    """The best fitness found within ``budget`` simulation steps (nan before the first evaluation)."""
    from bsr_gym.optimizers.plots import best_until

    return float(best_until(history, history["steps"], budget))


def verdict(done: dict[str, list[dict]], steps: int, seeds: int, methods: tuple[str, ...] = tuple(METHODS)) -> list[str]:
    """The plain statement for one figure: which representation and which optimizer won, by how much,
    and who leads at each smaller budget. ``done``: label -> that method's records. A cell of the
    2 x 2 (representation x optimizer family) is its best method by the mean replayable fitness (what
    a user keeps: a search's best controller, an agent's final deterministic policy). It is provisional
    while any of ``methods`` has fewer than ``seeds`` records, none included (a method not run yet)."""
    kept = {label: float(np.mean([r["replayable"] for r in rs])) for label, rs in done.items()}
    if not kept:
        return []
    lines = []
    partial = [f"{label} ({len(done.get(label, []))})" for label in methods if len(done.get(label, [])) < seeds]
    if partial:
        lines.append(f"Provisional: fewer than {seeds} seeds recorded for {', '.join(partial)}.")

    def best_of(representation: str | None = None, family: str | None = None) -> tuple[str, float] | None:
        cell = [(label, value) for label, value in kept.items()
                if representation in (None, METHODS[label][0]) and family in (None, METHODS[label][1])]
        return max(cell, key=lambda item: item[1], default=None)

    def margin(a: tuple[str, float], b: tuple[str, float]) -> str:
        ratio = f", {a[1] / b[1]:.1f}x" if a[1] > 0 and b[1] > 0 else ""
        return f"**{a[0]}** {a[1]:.3f} against {b[0]} {b[1]:.3f} (by {a[1] - b[1]:.3f}{ratio})"

    def compare(what: str, key: str, values: tuple[str, str], within: str, among: tuple[str, ...]) -> None:
        for other in among:
            first, second = (best_of(**{key: v, within: other}) for v in values)
            if first and second:
                a, b = sorted((first, second), key=lambda item: -item[1])
                lines.append(f"- {what}, with {other}: {margin(a, b)}")
            else:
                lines.append(f"- {what}, with {other}: not all recorded")

    overall = sorted(kept.items(), key=lambda item: -item[1])
    lines.append(f"- Winner: {margin(overall[0], overall[1]) if len(overall) > 1 else overall[0][0]}")
    compare("Representation", "representation", ("BSR", "neural"), "family", ("evolution", "RL"))
    compare("Optimizer", "family", ("evolution", "RL"), "representation", ("BSR", "neural"))
    leaders = []
    for budget in (b for b in BUDGETS if b <= steps):
        at = {label: np.mean([best_at(history_of(r), budget) for r in rs]) for label, rs in done.items()}
        at = {label: v for label, v in at.items() if np.isfinite(v)}
        if at:
            label = max(at, key=at.get)
            leaders.append(f"{budget:,}: {label} ({at[label]:.3f})")
    if leaders:
        lines.append(f"- Best so far (mean over seeds) leads at each budget: {'; '.join(leaders)}")
    rising = [f"{label} ({rise[0]:.3f} at {steps // 2:,}, {rise[1]:.3f} at {steps:,})"
              for label, rs in done.items() if (rise := still_rising(rs, steps))]
    lines.append(f"- Still rising (best so far up more than {RISING:.0%} in the second half of the budget): "
                 f"{'; '.join(rising) or 'none'}")
    return lines


def still_rising(runs: list[dict], steps: int) -> tuple[float, float] | None:
    """(best so far at half the budget, at the budget), means over seeds, when it rose more than
    ``RISING`` of the final value in between; None when it did not (or a run is not past half)."""
    half, end = (float(np.mean([best_at(history_of(r), b) for r in runs])) for b in (steps // 2, steps))
    return (half, end) if end - half > RISING * abs(end) else None  # False for nan


def extended(records: Path, env_id: str, label: str, steps: int, seeds: int) -> bool:
    """Whether ``label`` on ``env_id`` runs again at ``EXTEND`` x ``steps``: every seed is recorded at
    ``steps``, its best so far was still rising there, and a run EXTEND times as long would cost at most
    ``EXTEND_CPU_HOURS`` (from its own CPU time)."""
    paths = [record_of(records, env_id, label, seed, steps) for seed in range(seeds)]
    if not all(path.is_file() for path in paths):
        return False
    runs = [json.loads(path.read_text()) for path in paths]
    cpu = np.mean([history_of(r)["cpu"][-1] for r in runs])  # nan for records from before the cpu column
    return still_rising(runs, steps) is not None and EXTEND * cpu <= EXTEND_CPU_HOURS * 3600


def report(records: Path, steps: int, seeds: int, base: int | None = None) -> None:
    """The table (``table.md``) and the curves of every recorded run of a budget, beside their records.

    ``base``: ``steps`` is the extension of the ``base`` budget, so a method not run again (it had
    stopped rising at ``base``, or a longer run costs too much) stands in with its ``base`` runs."""
    import gymnasium as gym

    import bsr_gym  # noqa: F401
    from bsr_gym.optimizers import plots

    lines = [f"Budget: {steps:,} simulation steps per run; fitness over the recorded seeds: mean [min, max].", ""]
    recorded = []  # every record of this budget the tables read (not the stand-ins)
    summary = {label: {} for label in METHODS}  # label -> env id -> its cell in the table of every figure
    for env_id in ENVS:
        env = gym.make(env_id)
        per_evaluation = env.unwrapped.n_steps
        env.close()
        lines += [f"### {env_id} (a full evaluation: {per_evaluation} steps)", "",
                  "| method | representation | optimizer | seeds done | best | replayable | CPU (s) | wall (s) |",
                  "|---|---|---|---|---|---|---|---|"]
        groups, by_label, marks = {}, {}, set()
        for label, (representation, family, _, _, _) in METHODS.items():
            paths = [record_of(records, env_id, label, s, steps) for s in range(seeds)]
            done = [json.loads(p.read_text()) for p in paths if p.is_file()]
            shown = label
            if not done and base is not None and not extended(records, env_id, label, base, seeds):
                done = [json.loads(p.read_text()) for s in range(seeds)
                        if (p := record_of(records, env_id, label, s, base)).is_file()]
                if done:
                    mark = "‡" if still_rising(done, base) else "†"  # ‡: still rising, too costly to run again
                    shown = f"{label} {mark}"
                    marks.add(mark)
            if not done:
                lines.append(f"| {label} | {representation} | {family} | 0 | | | | |")
                continue
            histories = [history_of(r) for r in done]
            groups[label], by_label[label] = histories, done
            recorded += done if shown == label else []
            best = np.array([h["best"][-1] for h in histories])
            kept = np.array([r["replayable"] for r in done])
            wall = np.mean([h["elapsed"][-1] for h in histories])
            cpu = np.mean([h["cpu"][-1] for h in histories])  # nan for a record without the cpu column
            lines.append(f"| {shown} | {representation} | {family} | {len(done)} | {best.mean():.3f} "
                         f"[{best.min():.3f}, {best.max():.3f}] | {kept.mean():.3f} [{kept.min():.3f}, "
                         f"{kept.max():.3f}] | {cpu:.0f} | {wall:.0f} |")
            summary[label][env_id] = f"{kept.mean():.3f}{shown[len(label):]}" + (f" ({len(done)} of {seeds})" if len(done) < seeds else "")
        notes = {"†": f"† not run at {steps:,}: its best so far had stopped rising at {base:,}, so its {base:,}-step "
                      "runs stand in (holding their last value)",
                 "‡": f"‡ still rising at {base:,}, not run again (a run of {steps:,} steps would cost over "
                      f"{EXTEND_CPU_HOURS:g} CPU hours): its {base:,}-step result is a lower bound"} if marks else {}
        lines += [""] + [notes[mark] for mark in sorted(marks)] + ["", *verdict(by_label, steps, seeds), ""]
        if groups:
            name = env_id.split("/")[1]
            plots.spread(groups, records / f"steps-{steps}" / f"steps_{name}.png", title=f"{env_id}: best so far against steps",
                         per_evaluation=per_evaluation)
            # the machine is shared: CPU seconds, which other work does not inflate, are the time axis
            timed = {label: hs for label, hs in groups.items() if all(np.isfinite(h["cpu"][-1]) for h in hs)}
            if timed:
                plots.spread(timed, records / f"steps-{steps}" / f"cpu_{name}.png",
                             title=f"{env_id}: best so far against CPU time (one core)", cpu_time=True)
            # what each run would leave if it stopped there: RL's deterministic policy, a search's best controller
            left = {label: [policy_curve(r, label) for r in rs] for label, rs in by_label.items()}
            left = {label: curves for label, curves in left.items() if all(c is not None for c in curves)}
            plots.spread(left, records / f"steps-{steps}" / f"policy_{name}.png", per_evaluation=per_evaluation,
                         title=f"{env_id}: the policy a run leaves (agents: deterministic)",
                         ylabel="return of the policy left")
    cpu = sum(r["history"].get("cpu", [np.nan])[-1] for r in recorded)
    wall = sum(r["history"]["elapsed"][-1] for r in recorded)
    overview = ["", "Every figure at once: the replayable fitness (a search's best controller, an agent's final policy "
                "acting deterministically), mean over seeds:", "",
                "| method | " + " | ".join(e.split("/")[1] for e in ENVS) + " |", "|---" * (len(ENVS) + 1) + "|",
                *[f"| {label} | " + " | ".join(cells.get(e, "") for e in ENVS) + " |" for label, cells in summary.items()]]
    lines[1:1] = [f"Recorded: {len(recorded)} of {len(ENVS) * len(METHODS) * seeds} runs, {cpu / 3600:.1f} CPU hours "
                  f"({wall / 3600:.1f} hours of the runs' wall clocks, on a shared machine).", *overview]
    (records / f"steps-{steps}").mkdir(parents=True, exist_ok=True)
    (records / f"steps-{steps}" / "table.md").write_text("\n".join(lines))
    print("\n".join(lines))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=STEPS)
    parser.add_argument("--seeds", type=int, default=SEEDS)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs in parallel, one core each")
    parser.add_argument("--only", nargs="*", choices=sorted(METHODS), default=list(METHODS))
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
                       f"(is it the study's --records folder, e.g. docs/rl_study_results?)\n")
    longer = args.steps * EXTEND
    if not args.report:
        # a whole table at seed 0 first (every cell of representation x optimizer), then the next seed;
        # SAC (hours a run) after every other run, so the other methods' seeds come in first
        jobs = [(env_id, label, seed, args.steps, str(out), str(records)) for label in args.only for seed in range(args.seeds)
                for env_id in args.envs]
        jobs.sort(key=lambda job: (job[1] == "mlp sac", job[2], RUN_ORDER.index(job[1])))
        first, sac = [job for job in jobs if job[1] != "mlp sac"], [job for job in jobs if job[1] == "mlp sac"]
        started = time.perf_counter()
        with ProcessPoolExecutor(args.jobs) as pool:
            list(pool.map(run, first))
            # more where a curve is still rising: those methods again at EXTEND x the budget, in their own
            # folders, before SAC: a run of minutes is recorded within a session, where a SAC run (hours)
            # is lost with its folder when a session's machine is not the next one's
            again = [(env_id, label, seed, longer, str(out / f"steps-{longer}"), str(records))
                     for label in args.only for env_id in args.envs
                     if args.extend and extended(records, env_id, label, args.steps, args.seeds) for seed in range(args.seeds)]
            later = sorted(sac + again, key=lambda job: (job in sac, job[2], RUN_ORDER.index(job[1])))
            list(pool.map(run, later))
        print(f"{len(jobs) + len(again)} runs in {time.perf_counter() - started:.0f} s")
    report(records, args.steps, args.seeds)
    if (records / f"steps-{longer}").is_dir():
        report(records, longer, args.seeds, base=args.steps)


if __name__ == "__main__":
    main()
