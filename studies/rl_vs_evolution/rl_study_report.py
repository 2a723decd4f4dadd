"""The report of studies/rl_vs_evolution/rl_study.py, from records only: the table, the plain verdict for each figure
(which representation and which optimizer won, by how much, and where the answer changes with budget),
the curves against steps and CPU time, and which methods run again at a longer budget."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rl_study_methods import ABLATIONS, ENVS, EXTEND, EXTEND_CPU_HOURS, METHODS, RISING, method_of, record_of

BUDGETS = (100_000, 200_000, 500_000, 1_000_000, 2_000_000, 5_000_000, 10_000_000)  # where the report asks who leads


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
    if method_of(label)[0][3] != "twin":
        return history_of(record)
    policy = record.get("policy") or {}
    if not policy.get("return"):
        return None
    return history_of({"history": {"index": policy["episodes"], "best": policy["return"], "elapsed": policy["elapsed"],
                                   "steps": policy["steps"], "cpu": policy["cpu"]}})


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


def row(runs: list[dict]) -> str:
    """A method's cells of a table: seeds done, best and replayable (mean [min, max]), CPU and wall seconds."""
    histories = [history_of(r) for r in runs]
    best = np.array([h["best"][-1] for h in histories])
    kept = np.array([r["replayable"] for r in runs])
    wall = np.mean([h["elapsed"][-1] for h in histories])
    cpu = np.mean([h["cpu"][-1] for h in histories])  # nan for a record without the cpu column
    return (f"{len(runs)} | {best.mean():.3f} [{best.min():.3f}, {best.max():.3f}] | {kept.mean():.3f} "
            f"[{kept.min():.3f}, {kept.max():.3f}] | {cpu:.0f} | {wall:.0f}")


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
            groups[label], by_label[label] = [history_of(r) for r in done], done
            recorded += done if shown == label else []
            lines.append(f"| {shown} | {representation} | {family} | {row(done)} |")
            kept = np.mean([r["replayable"] for r in done])
            summary[label][env_id] = f"{kept:.3f}{shown[len(label):]}" + (f" ({len(done)} of {seeds})" if len(done) < seeds else "")
        notes = {"†": f"† not run at {steps:,}: its best so far had stopped rising at {base:,}, so its {base:,}-step "
                      "runs stand in (holding their last value)",
                 "‡": f"‡ still rising at {base:,}, not run again (a run of {steps:,} steps would cost over "
                      f"{EXTEND_CPU_HOURS:g} CPU hours): its {base:,}-step result is a lower bound"} if marks else {}
        lines += [""] + [notes[mark] for mark in sorted(marks)] + ["", *verdict(by_label, steps, seeds), ""]
        ablated = {label: runs for label, (_, _, envs) in ABLATIONS.items() if env_id in envs and base is None
                   and (runs := [json.loads(p.read_text()) for s in range(seeds)
                                 if (p := record_of(records, env_id, label, s, steps)).is_file()])}
        if ablated:  # beside their methods, not in the verdicts (another action interface)
            lines += ["Ablations, each against its method (not in the verdicts above):", "",
                      "| ablation | env keywords | seeds done | best | replayable | CPU (s) | wall (s) | its method's replayable |",
                      "|---|---|---|---|---|---|---|---|"]
            for label, runs in ablated.items():
                method, env_kwargs, _ = ABLATIONS[label]
                against = [r["replayable"] for r in by_label.get(method, [])]
                shown = f"{np.mean(against):.3f} [{min(against):.3f}, {max(against):.3f}]" if against else ""
                lines.append(f"| {label} | {json.dumps(env_kwargs)} | {row(runs)} | {shown} |")
                groups[label], recorded = [history_of(r) for r in runs], recorded + runs
                by_label = {**by_label, label: runs}  # for the plots, after the verdict
            lines.append("")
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
    # an extension's runs are those of the methods still rising at the base budget (as far as recorded)
    planned = seeds * (len(ENVS) * len(METHODS) + sum(len(envs) for _, _, envs in ABLATIONS.values()) if base is None else
                       sum(extended(records, env_id, label, base, seeds) for env_id in ENVS for label in METHODS))
    lines[1:1] = [f"Recorded: {len(recorded)} of {planned} runs, {cpu / 3600:.1f} CPU hours "
                  f"({wall / 3600:.1f} hours of the runs' wall clocks, on a shared machine).", *overview]
    (records / f"steps-{steps}").mkdir(parents=True, exist_ok=True)
    (records / f"steps-{steps}" / "table.md").write_text("\n".join(lines))
    print("\n".join(lines))
