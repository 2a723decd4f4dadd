"""The test suite's own cost: wall time, time per file, slowest tests and peak memory per process.

    python benchmarks/bench_suite.py                       # the whole suite, as `make test` runs it
    python benchmarks/bench_suite.py --workers 1 tests/test_metrics.py

It runs pytest as ``make test`` does (``-n WORKERS --dist loadgroup``) with a small plugin that
records, in each worker, every test's time and how far it raised the worker's peak resident
memory, and the worker's own peak and its children's largest peak (subprocesses a test starts).
It prints the suite's wall time, the seconds and CPU seconds each file took summed over its
tests (the share of the suite's worker time), the slowest tests, the tests that waited longest
with their CPU idle (waiting on Ray, a browser or a sleep), and
when each worker finished (a worker done early while the other runs on is time the suite loses),
and each worker's peak RSS against the 2 GB bar. ``--save FILE`` writes every test's row as JSON.
The process's exit status is pytest's.
"""
from __future__ import annotations

from bsr_gym.cli.common import OneLineParser
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BAR_MB = 2048

# Loaded into pytest with -p; it writes one JSON file per worker into $BSR_SUITE_REPORT.
PLUGIN = '''
import json, os, resource, time
import pytest

_rows = []

def _peak_mb(who):
    return resource.getrusage(who).ru_maxrss / 1024  # kB on Linux

def _now_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20

def _cpu():
    t = os.times()  # this worker's and its finished subprocesses' CPU seconds
    return t.user + t.system + t.children_user + t.children_system

@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    before, started, cpu, at = _peak_mb(resource.RUSAGE_SELF), time.perf_counter(), _cpu(), time.time()
    yield
    _rows.append([item.nodeid, time.perf_counter() - started, _peak_mb(resource.RUSAGE_SELF) - before,
                  _now_mb(), _cpu() - cpu, at])

def pytest_sessionfinish(session):
    folder = os.environ["BSR_SUITE_REPORT"]
    name = os.environ.get("PYTEST_XDIST_WORKER", "main")
    with open(os.path.join(folder, name + ".json"), "w") as f:
        json.dump({"tests": _rows, "peak_mb": _peak_mb(resource.RUSAGE_SELF),
                   "children_peak_mb": _peak_mb(resource.RUSAGE_CHILDREN)}, f)
'''


def _children_cpu() -> float:
    """User and system CPU seconds of every finished child process and its descendants."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", default="auto", help="pytest-xdist workers (default: auto, at most 4, as make test)")
    parser.add_argument("--slowest", type=int, default=15, help="how many of the slowest tests to list")
    parser.add_argument("--save", type=Path, help="write every test's row (node id, seconds, CPU seconds, worker, "
                        "start in seconds from the suite's start) to this JSON file")
    parser.add_argument("tests", nargs="*", help="test files or node ids (default: the whole suite)")
    args = parser.parse_args()
    if args.workers != "auto" and not (args.workers.isdigit() and int(args.workers) >= 1):
        parser.error("--workers is a positive integer or auto")
    with tempfile.TemporaryDirectory() as folder:
        Path(folder, "bsr_suite_plugin.py").write_text(PLUGIN)
        env = {**os.environ, "BSR_SUITE_REPORT": folder,
               "PYTHONPATH": os.pathsep.join([folder, os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
        command = [sys.executable, "-m", "pytest", "-q", "-p", "bsr_suite_plugin", "-p", "no:cacheprovider", "-n", args.workers,
                   "--maxprocesses", "4", "--dist", "loadgroup", *(args.tests or [])]
        started, cpu_before, epoch = time.perf_counter(), _children_cpu(), time.time()
        done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True)
        wall, cpu = time.perf_counter() - started, _children_cpu() - cpu_before
        reports = {p.stem: json.loads(p.read_text()) for p in Path(folder).glob("*.json")}
    lines = done.stdout.strip().splitlines()
    summary = lines[-1] if lines else done.stderr[-500:]
    print(f"suite: {wall:.0f} s wall on {args.workers} workers ({summary}); {cpu:.0f} CPU s in all its processes, "
          f"{cpu / wall:.2f} cores busy on average of the {os.cpu_count()} here")
    for line in lines:
        if line.startswith(("FAILED", "ERROR")):
            print(" ", line)
    if not reports:
        print(done.stdout[-3000:], done.stderr[-3000:], sep="\n")
        return done.returncode or 1
    tests = [row for report in reports.values() for row in report["tests"]]
    per_file: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0])
    for nodeid, seconds, _, _, cpu, _ in tests:
        per_file[nodeid.split("::")[0]][0] += seconds
        per_file[nodeid.split("::")[0]][1] += cpu
    busy = sum(seconds for seconds, _ in per_file.values())
    print(f"\ntime per file (summed over its tests; {busy:.0f} s of worker time in all; CPU: the worker's and the "
          f"subprocesses' it waited for, not Ray's or browsers'):")
    for name, (seconds, cpu) in sorted(per_file.items(), key=lambda kv: -kv[1][0]):
        print(f"  {seconds:7.1f} s  {100 * seconds / busy:5.1f} %  {cpu:7.1f} CPU s  {name}")
    print(f"\nthe {args.slowest} slowest tests (wall, CPU):")
    for nodeid, seconds, _, _, cpu, _ in sorted(tests, key=lambda row: -row[1])[:args.slowest]:
        print(f"  {seconds:7.1f} s {cpu:7.1f} CPU s  {nodeid}")
    print("\nthe tests that waited longest with their CPU idle (wall minus CPU):")
    for nodeid, seconds, _, _, cpu, _ in sorted(tests, key=lambda row: row[4] - row[1])[:10]:
        print(f"  {seconds - cpu:7.1f} s idle of {seconds:.1f} s  {nodeid}")
    print("\nthe tests that raised a worker's peak memory most:")
    for nodeid, _, grew, *_ in sorted(tests, key=lambda row: -row[2])[:5]:
        print(f"  +{grew:6.0f} MB  {nodeid}")
    # memory still held after a test: what a worker carries on to the next ones
    kept = [(row[3] - before[3], row[0]) for report in reports.values()
            for before, row in zip(report["tests"], report["tests"][1:])]
    print("\nthe tests after which a worker held the most more memory than before them:")
    for grew, nodeid in sorted(kept, reverse=True)[:5]:
        print(f"  +{grew:6.0f} MB  {nodeid}")
    print("\nwhen each worker ran (seconds from the suite's start):")
    for name, report in sorted(reports.items()):
        rows = report["tests"]
        if rows:
            first, last = rows[0][5] - epoch, rows[-1][5] + rows[-1][1] - epoch
            print(f"  {name}: {len(rows)} tests, busy {sum(r[1] for r in rows):.0f} s, from {first:.0f} s to {last:.0f} s")
    if args.save:
        args.save.write_text(json.dumps([{"test": row[0], "seconds": row[1], "cpu_seconds": row[4], "worker": name,
                                          "start": row[5] - epoch} for name, report in sorted(reports.items())
                                         for row in report["tests"]], indent=0))
    print(f"\npeak resident memory per process (bar {BAR_MB} MB):")
    worst = 0.0
    for name, report in sorted(reports.items()):
        worst = max(worst, report["peak_mb"], report["children_peak_mb"])
        print(f"  {name}: {report['peak_mb']:.0f} MB itself, {report['children_peak_mb']:.0f} MB its largest "
              f"subprocess")
    print(f"  largest: {worst:.0f} MB ({'within' if worst <= BAR_MB else 'OVER'} the bar)")
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
