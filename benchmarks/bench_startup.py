"""How fast the commands a newcomer types first answer: --help, list, and a short search's first batch.

    python benchmarks/bench_startup.py              # 3 rounds of each, the median
    python benchmarks/bench_startup.py --rounds 1 --budget 20

Each command runs as a user runs it, in a fresh process. For the search (``train`` on Mr. Jello's
jump, all cores, the default optimizer) it prints the wall time to its first result, which
counts the interpreter, the imports, the workers' start-up and the first batch (the train's
progress lines in a log are timed from the command's start), and the whole run; and the same
search on the compiled engine (``backend=numba``, whose first batch also compiles). The bars
the commands are held to: ``--help`` and ``list`` under 1 s, a 100-evaluation search's first
batch under 3 s.
"""
from __future__ import annotations

from bsr_gym.cli.common import OneLineParser
import re
import statistics
import subprocess
import sys
import tempfile
import time

COMMAND = [sys.executable, "-m", "bsr_gym.cli"]
FIRST = re.compile(r": \d+/\d+ evals, best [-\d.]+, ([\d.]+) s")


def timed(args: list[str]) -> tuple[float, str]:
    started = time.perf_counter()
    done = subprocess.run([*COMMAND, *args], capture_output=True, text=True, check=True)
    return time.perf_counter() - started, done.stderr


def search(budget: int, extra: list[str]) -> tuple[float, float]:
    """(seconds to the first result, seconds in all) of one ``train`` in a fresh folder."""
    with tempfile.TemporaryDirectory() as folder:
        seconds, log = timed(["train", "BSR/MrJelloJump-v0", "--budget", str(budget), "--out", f"{folder}/run",
                              "--no-media", *extra])
    first = FIRST.search(log)
    return float(first.group(1)) if first else float("nan"), seconds


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--budget", type=int, default=100)
    args = parser.parse_args()
    if args.rounds < 1 or args.budget < 1:
        parser.error("--rounds and --budget must be positive")
    rows = {"bsr-gym --help": [], "bsr-gym list": [], "train: first result": [], "train: whole": [],
            "train backend=numba: first result": [], "train backend=numba: whole": []}
    for _ in range(args.rounds):
        rows["bsr-gym --help"].append(timed(["--help"])[0])
        rows["bsr-gym list"].append(timed(["list"])[0])
        first, whole = search(args.budget, [])
        rows["train: first result"].append(first)
        rows["train: whole"].append(whole)
        first, whole = search(args.budget, ["--env-kwarg", "backend=numba"])
        rows["train backend=numba: first result"].append(first)
        rows["train backend=numba: whole"].append(whole)
    print(f"median of {args.rounds} round(s), {args.budget}-evaluation searches, wall seconds:")
    for name, values in rows.items():
        print(f"  {name:36s} {statistics.median(values):7.2f}")
    whole = statistics.median(rows["train: whole"])
    print(f"  start-up and first batch are {statistics.median(rows['train: first result']) / whole:.0%} of the search")


if __name__ == "__main__":
    main()
