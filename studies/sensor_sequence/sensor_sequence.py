"""The paper's footnote, tested: do controllers with senses concatenate better than time-based ones?

    python studies/sensor_sequence/sensor_sequence.py              # search the sensor walk, turn, walk (resumable), then report
    python studies/sensor_sequence/sensor_sequence.py --report     # only the held-out comparison of what has finished
    python studies/sensor_sequence/sensor_sequence.py --report --ship   # ship the sensor segments that pass their bars

Rex's shipped time-based walk, turn and walk-again are played one after another from the held-out
flat set's starts and pushes (bsr_gym.robustness.sequence_report: 24 scenarios, each segment from
the exact state the one before left him in). Beside them, the same three motions as sensor BSR
controllers, searched in the same order: each segment from a sensor seed imitating its
time-based counterpart from where the sensor segments before left Rex
(bsr_gym.optimizers.seeding), then ``--budget`` evaluations of the paper's stochastic hill
climber on the segment's own task (the 4.17 s nominal start, as the time-based ones were
found). Which kind survives more of the held-out sequences?
"""
from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np

import bsr_gym  # noqa: F401  (registers the envs)
from bsr_gym import optimizers, pretrained
from bsr_gym.optimizers.seeding import seed_from_time
from bsr_gym.robustness import sequence_report
from bsr_gym.cli.common import OneLineParser

SEGMENTS = (("BSR/RexWalk-v0", "rex-walk"), ("BSR/RexTurn-v0", "rex-turn"), ("BSR/RexWalk-v0", "rex-walk-again"))


def search(out: Path, budget: int, start: bool = True) -> list[np.ndarray] | None:
    """The sensor controllers of the three segments, searching (or resuming) what is not done."""
    found: list[np.ndarray] = []
    for k, (env_id, teacher) in enumerate(SEGMENTS):
        folder = out / f"{k}-{teacher}"
        kwargs = {"controller": "sensor", **({"prelude": [x.tolist() for x in found]} if found else {})}
        if not optimizers.RunFolder(folder).finished:
            if not start:
                return None
            seed_path = out / f"{k}-{teacher}.seed.json"
            if not seed_path.exists():
                started = time.perf_counter()
                seed = seed_from_time(env_id, pretrained.load(teacher).x, kwargs)
                seed_path.parent.mkdir(parents=True, exist_ok=True)
                seed_path.write_text(json.dumps({"from": teacher, **seed.as_dict()}, indent=1))
                print(f"segment {k}: sensor seed from {teacher}: fitness {seed.fitness:.4f} "
                      f"({time.perf_counter() - started:.0f} s)", flush=True)
            x0 = json.loads(seed_path.read_text())["x"]
            resume = (folder / "checkpoint.pkl").exists()
            if not resume and folder.exists():
                shutil.rmtree(folder)  # killed before its first checkpoint
            result = optimizers.optimize(env_id, "shc", budget=budget, seed=k, workers=1, env_kwargs=kwargs, out=folder,
                                         resume=resume, checkpoint_every=100, x0=x0)
            print(f"segment {k} ({teacher}): best {result.best_fitness:.4f}", flush=True)
        found.append(np.array(json.loads((folder / "best.json").read_text())["x"], float))
    return found


SHIPPED_AS = ("rex-walk-sensor", "rex-turn-sensor", "rex-walk-again-sensor")  # the sequence rex-walk-turn-walk-sensor


def report(out: Path, budget: int, ship: bool = False) -> None:
    from bsr_gym.metrics import motion_report

    kinds = {"time-based (shipped)": [(env_id, pretrained.load(name).x, {}) for env_id, name in SEGMENTS]}
    sensor = search(out, 0, start=False)
    if sensor is None:
        print("the sensor segments are not all searched yet")
    else:
        kinds["sensor (searched here)"] = [(env_id, x, {"controller": "sensor"}) for (env_id, _), x in zip(SEGMENTS, sensor)]
        reports = []
        for k, ((env_id, name), x) in enumerate(zip(SEGMENTS, sensor)):
            kwargs = {"controller": "sensor", **({"prelude": sensor[:k]} if k else {})}
            checked = motion_report(env_id, x, kwargs)
            reports.append((env_id, kwargs, x, checked))
            print(f"sensor {name}: fitness {checked.fitness:.4f} from the nominal start, paper bars passed: {checked.passed}")
            print("\n".join(checked.lines()))
        if ship and all(r[3].passed for r in reports):
            for k, ((env_id, kwargs, x, checked), (_, teacher)) in enumerate(zip(reports, SEGMENTS)):
                folder = out / f"{k}-{teacher}"
                history = optimizers.load_history(folder)
                seed = json.loads((out / f"{k}-{teacher}.seed.json").read_text())
                provenance = {"optimizer": "shc", "seed": k, "budget": budget, "evaluations": len(history),
                              "seconds": round(float(history["elapsed"][-1]), 1), "segment": k,
                              "seeded_from": teacher, "seed_evaluations": seed["evaluations"],
                              "seed_seconds": seed["seconds"], "seed_fitness": seed["fitness"],
                              "search": "python studies/sensor_sequence/sensor_sequence.py"}
                print("shipped", pretrained.save(SHIPPED_AS[k], env_id, kwargs, x, checked.fitness, provenance, checked,
                                                 default=False))
    for kind, segments in kinds.items():
        results = sequence_report(segments)
        falls = [sum(r.fell_in == k for r in results) for k in range(len(SEGMENTS))]
        print(f"{kind}: {sum(r.survived for r in results)} of {len(results)} held-out sequences survived; "
              f"falls in walk {falls[0]}, turn {falls[1]}, second walk {falls[2]}")


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=2000, help="shc evaluations per segment")
    parser.add_argument("--out", default="runs/sensor-sequence")
    parser.add_argument("--report", action="store_true")
    parser.add_argument("--ship", action="store_true", help="ship the sensor walk, turn, walk if all pass their bars")
    args = parser.parse_args()
    out = Path(args.out)
    if not args.report:
        search(out, args.budget)
    report(out, args.budget, args.ship)


if __name__ == "__main__":
    main()
