"""How far a replay of each shipped controller is from its recorded fitness, per OpenBLAS kernel set.

    python benchmarks/blas_agreement.py [--kernels machine default SkylakeX Haswell] [--only NAME ...]

numpy's dot products go to OpenBLAS, which picks its kernels by CPU unless ``OPENBLAS_CORETYPE``
names them (some machines here set it, with ``OPENBLAS_L2_SIZE``, where older OpenBLAS builds
fail); kernels sum in different orders, so the last bits of a motion depend on them. Each kernel
set runs in its own interpreter (the variables are read when numpy loads OpenBLAS) and replays
every shipped controller: "machine" with the environment as it is, "default" with both variables
unset (OpenBLAS's own choice), a kernel's name with it set and ``OPENBLAS_L2_SIZE`` unset. Printed: the kernels OpenBLAS ran, how many
replays are bit for bit the recorded fitness, and the largest relative difference, with its
controller. ``bsr_gym.pretrained.REPLAY_RTOL`` comes from this table. A kernel set the CPU lacks
the instructions for is skipped (OpenBLAS falls back to another, which the table would misname).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

from bsr_gym.cli.common import OneLineParser

REPLAY = """
import json, sys
from bsr_gym import pretrained
from bsr_gym.suites.machine import blas_kernels
kernels = blas_kernels().split(",")
rows = {shipped.name: (shipped.replay()[0], shipped.fitness) for shipped in map(pretrained.load, sys.argv[1:])}
print(json.dumps({"kernels": kernels, "rows": rows}))
"""


def replays(kernels: str, names: list[str]) -> dict:
    """{"kernels": what OpenBLAS ran, "rows": {name: (replayed, recorded)}} under ``kernels``."""
    env = dict(os.environ)
    if kernels != "machine":  # this command alone: the tests and CI keep the machine's setting
        env.pop("OPENBLAS_CORETYPE", None)
        env.pop("OPENBLAS_L2_SIZE", None)
    if kernels not in ("machine", "default"):
        env["OPENBLAS_CORETYPE"] = kernels
    said = subprocess.run([sys.executable, "-c", REPLAY, *names], capture_output=True, text=True, env=env, check=True)
    return json.loads(said.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kernels", nargs="+", default=["machine", "default", "SkylakeX", "Haswell"],
                        help="OPENBLAS_CORETYPE values ('machine': as set here; 'default': OpenBLAS's own choice)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="these shipped controllers (default: every one)")
    args = parser.parse_args()
    from bsr_gym import pretrained

    names = args.only or pretrained.names()
    unknown = sorted(set(names) - set(pretrained.names()))
    if unknown:
        parser.error(f"no shipped controller named {', '.join(unknown)}; bsr-gym list prints them")
    flags = open("/proc/cpuinfo").read() if os.path.exists("/proc/cpuinfo") else ""
    cpu = next((line.split(":", 1)[1].strip() for line in flags.splitlines() if line.startswith("model name")), "?")
    print(f"CPU: {cpu}; AVX-512: {'yes' if ' avx512f' in flags else 'no'}; "
          f"OPENBLAS_CORETYPE here: {os.environ.get('OPENBLAS_CORETYPE', 'unset')}")
    print(f"{'asked':>10} {'ran':>10} {'bit for bit':>12} {'largest relative difference':>28}  controller")
    for kernels in args.kernels:
        if kernels in ("SkylakeX", "Cooperlake", "SapphireRapids") and " avx512f" not in flags:
            print(f"{kernels:>10}  skipped: this CPU has no AVX-512")
            continue
        found = replays(kernels, names)
        rows = found["rows"]
        same = sum(replayed == recorded for replayed, recorded in rows.values())
        worst = max(rows, key=lambda name: abs(rows[name][0] - rows[name][1]) / max(abs(rows[name][1]), 1.0))
        difference = abs(rows[worst][0] - rows[worst][1]) / max(abs(rows[worst][1]), 1.0)
        print(f"{kernels:>10} {','.join(found['kernels']):>10} {f'{same}/{len(rows)}':>12} {difference:28.2e}  {worst}")


if __name__ == "__main__":
    main()
