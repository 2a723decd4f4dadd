"""``bsr-gym bench-opt``: run optimizers through a benchmark suite and compare them with the references."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from bsr_gym.cli.common import Progress, key_values, usage_error

BENCH_FILE = "bench.json"  # what marks a folder as a benchmark's, and of which suite


def add_parser(commands) -> None:
    from bsr_gym.optimizers.evaluation import EXECUTORS
    from bsr_gym.suites import shipped

    bench = commands.add_parser("bench-opt", help="run optimizers through a benchmark suite (bsr-bench) and report "
                                "how they compare with the built-in optimizers' recorded runs")
    bench.add_argument("--suite", default="quick", help=f"a shipped suite ({', '.join(shipped())}) or a suite .toml file")
    bench.add_argument("--optimizer", nargs="+", required=True, metavar="NAME",
                       help="registered or plug-in optimizers to run (bsr-gym list names them)")
    bench.add_argument("--out", required=True, help="the benchmark's folder: a run folder per (task, optimizer, seed), "
                       "and report/")
    bench.add_argument("--seeds", nargs="+", type=int, default=None, help="(default: the suite's)")
    bench.add_argument("--workers", type=int, default=1, help="cells run at once, each in its own process (with "
                       "--executor ray: each cell's evaluations spread over the cluster)")
    bench.add_argument("--executor", default="process", choices=EXECUTORS)
    bench.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    bench.add_argument("--against", default="all", help="the references to compare with: all, none, or names "
                       "separated by commas (default: all)")
    bench.add_argument("--hp", action="append", default=[], metavar="OPTIMIZER:KEY=VALUE",
                       help="a hyperparameter of one of the optimizers")
    bench.add_argument("--records", default=None, metavar="FOLDER",
                       help="also write each optimizer's curves as a record file into FOLDER (how the references are made)")
    bench.add_argument("--no-plots", action="store_true", help="no PNGs in the report")
    bench.add_argument("--quiet", action="store_true", help="no progress bar")
    bench.set_defaults(run=_bench_opt)


def _hyperparameters(pairs: list[str], names: list[str]) -> dict[str, dict]:
    out: dict[str, dict] = {name: {} for name in names}
    for pair in pairs:
        name, sep, rest = pair.partition(":")
        if not sep or name not in out:
            raise ValueError(f"--hp expects OPTIMIZER:KEY=VALUE with OPTIMIZER one of {', '.join(names)}, got {pair!r}")
        out[name].update(key_values([rest], "--hp"))
    return out


def _claim(out: Path, suite_label: str) -> None:
    """Make ``out`` this benchmark's folder, or refuse: a file, or a folder holding something else."""
    from bsr_gym.optimizers.run_folder import write_atomic

    marker = out / BENCH_FILE
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file; give a folder for the benchmark")
    if marker.is_file():
        try:
            held = json.loads(marker.read_text()).get("suite")
        except (json.JSONDecodeError, UnicodeDecodeError, AttributeError):
            held = None
        if held != suite_label:
            raise ValueError(f"--out {out} holds a benchmark of suite {held!r}, not {suite_label!r}; choose another folder")
        return
    if out.is_dir() and any(out.iterdir()):
        raise ValueError(f"--out {out} is a folder with other files in it; a benchmark writes only into a new or empty folder "
                         "(or one of its own, to resume it)")
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(marker, json.dumps({"format": "bsr-bench/v1", "suite": suite_label}) + "\n")


def _bench_opt(args: argparse.Namespace) -> int:
    from bsr_gym.optimizers.base import check_name
    from bsr_gym.suites import load_suite, references, run_suite, write_report
    from bsr_gym.suites.machine import this_machine
    from bsr_gym.suites.run import cells

    suite = load_suite(args.suite)
    for name in args.optimizer:
        check_name(name)
    if len(set(args.optimizer)) < len(args.optimizer):
        return usage_error(f"--optimizer names each optimizer once, got {' '.join(args.optimizer)}")
    if args.workers < 1:
        return usage_error(f"--workers must be at least 1, got {args.workers}")
    if args.seeds is not None and (len(set(args.seeds)) < len(args.seeds) or min(args.seeds) < 0):
        return usage_error(f"--seeds must be distinct integers >= 0, got {args.seeds}")
    hyperparameters = _hyperparameters(args.hp, args.optimizer)
    shipped_references = references(suite.label)
    if args.against == "all":
        against = dict(shipped_references)
    elif args.against == "none":
        against = {}
    else:
        wanted = [n for n in args.against.split(",") if n]
        if unknown := [n for n in wanted if n not in shipped_references]:
            return usage_error(f"--against: no reference {unknown[0]!r} for suite {suite.label}; it has "
                               f"{', '.join(shipped_references) or 'none'}")
        against = {n: shipped_references[n] for n in wanted}
    out = Path(args.out)
    records_folder = Path(args.records) if args.records else None
    if records_folder is not None and records_folder.exists() and not records_folder.is_dir():
        return usage_error(f"--records {records_folder} is a file; give a folder")
    _claim(out, suite.label)
    total = len(cells(suite, args.optimizer, args.seeds))
    progress = Progress(total, 0, "cell", f"bench-opt {suite.label}", args.quiet)
    done = [0]

    def tick(cell) -> None:
        done[0] += 1
        progress.update(done[0], None)

    machine = {**this_machine(), "command": "bsr-gym bench-opt --suite " + args.suite + " --optimizer " + " ".join(args.optimizer)}
    try:
        records = run_suite(suite, args.optimizer, out, args.seeds, args.workers, args.executor, args.address,
                            hyperparameters, tick, machine)
    finally:
        progress.close()
    if records_folder is not None:
        from bsr_gym.optimizers.run_folder import write_atomic

        records_folder.mkdir(parents=True, exist_ok=True)
        for name, record in records.items():
            write_atomic(records_folder / f"{name}.json", record.as_json())
    compared = {**{n: r for n, r in against.items() if n not in records}, **records}
    report = write_report(suite, compared, against or records, list(records), out / "report", plots=not args.no_plots)
    print(report.read_text().split("## Per task")[0].rstrip())
    print(f"\nreport: {report}")
    return 0
