"""Can Bob walk through pushes at all? A foot-placement walker with 12 gains, tuned by CMA-ES.

    python studies/bob_sensor_walker/bob_feedback_walker.py     # 6 s, 10 s, then pushed training scenarios
    python studies/bob_sensor_walker/bob_feedback_walker.py --held-out runs/bob-walker/walker.json   # its held-out robustness

Not a BSR controller: an existence proof for the body, against which the BSR searches of
studies/robust_gaits/robust_gaits.py can be read. A state machine in the manner of SIMBICON swaps the stance
leg when the swing foot lands (or its time is up); the swing hip is aimed at a point that moves
with the centre of mass's offset from the stance foot and its velocity (``theta = theta0 + cd d
+ cv v``, fore-aft and sideways), the swing knee folds in the first half of the swing, and the
stance hip turns the pelvis back toward upright (pitch and roll). It plays through
:meth:`ArticulatedEnv.play_policy`, on the env's own figure, pushes and task.

    python studies/bob_sensor_walker/bob_feedback_walker.py --no-lag --resample --long --workers 2   # at the held-out horizon
    python studies/bob_sensor_walker/bob_feedback_walker.py --no-lag --resample --long --ease-lag --workers 2   # then the lag by steps

``--resample`` draws new pushes every generation (a fixed set of pushes is learnt as orbits through
it), ``--long`` adds 20 s pushed scenarios as the held-out set has (its walker survives 12 of the 24
without the lag), and ``--ease-lag`` then brings the sensor controller's lag in: 2, 5, 10, 25, 50 ms
(its walker survives 23 of the 24 under the 50 ms lag: the teacher of studies/bob_sensor_walker/bob_imitation.py).

    python studies/bob_sensor_walker/bob_feedback_walker.py --ship studies/bob_sensor_walker/walkers/bob-state-walker-lag50ms-1728.json

``--ship`` writes a state walker that passes Bob's robust bars as the package's reference walker,
``bsr_gym/pretrained/bob-biped-foot-placement-robust.json``: the same law as
``controller="foot-placement"`` of ``BSR/BobBiped-v0`` (:mod:`bsr_gym.controllers.foot_placement`),
its gains as that kind's vector. ``bsr-gym robustness bob-biped-foot-placement-robust`` then plays it
through the held-out set.

    python studies/bob_sensor_walker/bob_feedback_walker.py --senses --workers 2   # the walker that sees only the senses

With ``--senses``, a walker a bank of sensor rules could copy exactly (:class:`SenseWalker`):
the state walker reads the raw state, keeps a phase clock and a stance leg of its own, and falls
with any command lag; a sensor BSR controller has none of that. It reads the filtered, normalized
senses every 48 Hz, picks a posture, and follows it with the 50 ms lag. The sense walker is a
memoryless function of exactly those senses, played with exactly that lag. The stance leg is the
foot with the larger filtered contact force. The swing hip aims the swing leg in the world's frame
(the pelvis's tilt from the up vector taken off) at ``theta0 + cd d + cv v``, with ``d`` reckoned
from the stance leg's angles and the tilt; the same sideways. The swing knee folds while the
thigh is behind its aim by more than ``knee_margin``. The stance hip rights the pelvis with rate
damping, and the stance knee is straight.

    python studies/bob_sensor_walker/bob_feedback_walker.py --walker linear --workers 2   # a linear policy over the senses
    python studies/bob_sensor_walker/bob_feedback_walker.py --walker mlp --start runs/rl-study/BobBiped-v0/mlp-cmaes-0

With ``--walker linear`` or ``mlp``, the policy of ``BSR/BobBipedPolicy-v0`` (``a = clip(a_hold +
W s + b)``, or 16 tanh units between) over the same senses, with the same lag, from 0 (holding the
rest pose) or from a run of that env (``--start``; found there without the lag). It trains on the
same pushed scenarios as the sense walker, at CMA-ES's own population size.

The walkers themselves are in studies/bob_sensor_walker/bob_walkers.py; this script searches and tests them.
"""
from __future__ import annotations

import json
import pickle
import time
from pathlib import Path

import bsr_gym  # noqa: F401  (first: it imports PyBullet without its banner)
import cma
import gymnasium as gym
import numpy as np

from bsr_gym.controllers.sensor_bsr import COMMAND_TAU
from bsr_gym.robustness import held_out, training_scenarios
from bsr_gym.envs.policy_search import POLICIES
from bsr_gym.scenarios import as_scenarios
from bsr_gym.optimizers.run_folder import write_atomic
from bsr_gym.cli.common import OneLineParser

from bob_walkers import (GAINS, SENSE_GAINS, SENSE_START, START, FootPlacement,
                         LinearSenseWalker, NeuralSenseWalker, SenseWalker)

_WORKER: dict = {}


def _make_env():
    return gym.make("BSR/BobBiped-v0", controller="time").unwrapped


def _worker_fitness(task) -> float:
    """In a worker process: one candidate's fitness (each process has an env of its own)."""
    if "env" not in _WORKER:
        _WORKER["env"] = _make_env()
    return fitness(_WORKER["env"], *task)


def walker_of(kind: str, gains, env, lag: bool | float, filtered: bool = True):
    """A walker of ``kind`` for one motion on ``env``'s figure (``filtered`` False: a neural walker
    reading the senses unfiltered, a control)."""
    extra = {} if filtered or kind == "state" else {"filtered": False}
    return WALKERS[kind][0](gains, env.character, lag, **extra)


def fitness(env, gains, scenarios, lag: bool | float = False, kind: str = "state", filtered: bool = True) -> float:
    """The mean of Bob's task fitness over ``scenarios`` (the same number in any process)."""
    scores = []
    for scenario in scenarios:
        trajectory = env.play_policy(walker_of(kind, gains, env, lag, filtered), scenario)
        scores.append(env.task.diverged_fitness if trajectory.diverged else env.task.score(trajectory)[0])
    return float(np.mean(scores))


# The curriculum: (name, horizon, CMA-ES budget, sigma0, training-scenario keywords, lag). The first
# two push him on roughly forward at the start and not later; then the same with the sensor BSR's
# command lag (an imitating sensor controller has it); the last is held-out-like (any direction,
# one push mid-walk), from another seed than the held-out set's.
FORWARD = {"start": (0.1, 0.3), "directions": (-20, 20), "pushes": 0}
STAGES = (("6s-forward", 6.0, 1200, 0.2, {**FORWARD, "n": 4, "seed": 11}, False),
          ("10s-forward", 10.0, 3000, 0.05, {**FORWARD, "n": 4, "seed": 11}, False),
          ("10s-forward-lag", 10.0, 2000, 0.1, {**FORWARD, "n": 4, "seed": 11}, True),
          ("10s-pushed-lag", 10.0, 4000, 0.05, {"n": 8, "seed": 12}, True))
# --no-lag: the first two, then the held-out-like pushes without the lag (can the body walk through
# pushes at all, given the raw state and instant commands?)
NO_LAG_STAGES = (*STAGES[:2], ("10s-pushed", 10.0, 4000, 0.05, {"n": 8, "seed": 12}, False))
# --lag: the lag from the first stage on (the walker found without it falls within 2 s with even a
# 5 ms lag, and 2,000 evaluations with the lag from there found no walk)
LAG_STAGES = (("6s-forward-lag", 6.0, 3000, 0.2, {**FORWARD, "n": 4, "seed": 11}, True),
              ("10s-forward-lag", 10.0, 3000, 0.05, {**FORWARD, "n": 4, "seed": 11}, True),
              ("10s-pushed-lag", 10.0, 4000, 0.05, {"n": 8, "seed": 12}, True))


def search(env, start, stage, folder: Path, seed: int, pool=None, kind: str = "state", filtered: bool = True,
           resample: bool = False):
    """One stage of CMA-ES, checkpointed every generation in ``folder`` (a kill resumes there).

    ``resample`` (stages with pushes during the walk only): every generation meets new pushes (its
    own seed, the same for all its candidates), so no orbit through a fixed set pays; the stage's
    result is then CMA-ES's mean, scored on the stage's own fixed set."""
    name, horizon, budget, sigma, options, lag = stage
    options = dict(options)
    count, stage_seed = options.pop("n"), options.pop("seed")
    resample = resample and options.get("pushes", 1) > 0  # stages with pushes during the walk

    def scenarios_of(draw: int):
        return as_scenarios(training_scenarios(count, draw, horizon=horizon, **options))

    scenarios = scenarios_of(stage_seed)
    checkpoint = folder / f"{name}.pkl"
    if checkpoint.exists():
        es, best, spent = pickle.loads(checkpoint.read_bytes())
    else:
        population = {"popsize": WALKERS[kind][3]} if WALKERS[kind][3] else {}
        es = cma.CMAEvolutionStrategy(list(start), sigma, {"seed": seed, "verbose": -9, **population})
        best, spent = (-np.inf, None), 0.0
    started = time.perf_counter() - spent
    while es.countevals < budget:
        if resample:
            scenarios = scenarios_of(stage_seed * 100_000 + es.countiter)
        candidates = es.ask()
        scores = (pool.map(_worker_fitness, [(x, scenarios, lag, kind, filtered) for x in candidates]) if pool is not None
                  else [fitness(env, x, scenarios, lag, kind, filtered) for x in candidates])  # the same numbers either way
        es.tell(candidates, [-s for s in scores])
        if max(scores) > best[0]:
            best = (max(scores), [float(v) for v in candidates[int(np.argmax(scores))]])
        write_atomic(checkpoint, pickle.dumps((es, best, time.perf_counter() - started)))
        print(f"{name}: {es.countevals} evaluations, best {best[0]:.3f}"
              + (f" (this generation's pushes: mean {np.mean(scores):.3f})" if resample else "")
              + f", {time.perf_counter() - started:.0f} s", flush=True)
    if resample:
        mean = [float(v) for v in es.mean]
        best = (fitness(env, mean, scenarios_of(stage_seed), lag, kind, filtered), mean)
    return best, time.perf_counter() - started


# --long: then the held-out horizon (20 s, a push between 2 s and 15 s, as the held-out set has; its
# own scenario seed), for a walker whose pushes so far came between 2 s and 5 s of 10 s. Pushed
# scenarios only: a walk of 20 s scores about 60, a fall at 2.5 s about 2, so with the unpushed
# start in the set the search would improve that one walk and leave the pushes alone.
LONG_STAGE = ("20s-pushed-only", 20.0, 3000, 0.05, {"n": 12, "seed": 23, "nominal": False})
# --ease-lag: then the held-out horizon with the command lag brought in by steps (time constants 2, 5,
# 10, 25, then the sensor BSR's 50 ms): the walker found without any lag survives 12 of the 24
# held-out scenarios, and 2 with a 2 ms lag. The unpushed start is back in the set (the walker of
# pushes only falls there at 3.8 s), now that pushed walks score as much as it does.
# The last, at the sensor controller's lag, gets the budget: at 1,000 evaluations its generations
# were still climbing (mean 0.1 to 7), while those of 5-25 ms had stalled; by 1,728 its mean
# survives all 24 held-out flat scenarios under the lag (README.md).
EASED_LAG_STAGES = tuple((f"20s-pushed-lag{tau * 1000:g}ms", 20.0, budget, 0.05, {"n": 12, "seed": 24}, tau)
                         for tau, budget in ((0.002, 1000), (0.005, 1000), (0.01, 1000), (0.025, 1000), (COMMAND_TAU, 2000)))


# the sense walker: pushed starts in any direction and one push mid-walk, as the held-out set has
# (other seeds), and the command lag always (it is the lag a sensor controller has)
SENSE_STAGES = (("6s-pushed", 6.0, 1500, 0.2, {"n": 8, "seed": 21}, True),
                ("10s-pushed", 10.0, 2000, 0.1, {"n": 8, "seed": 22}, True))
# the neural sense walkers: the same, longer (hundreds of weights, CMA-ES's own population)
NEURAL_STAGES = (("6s-pushed", 6.0, 4000, 0.1, {"n": 8, "seed": 21}, True),
                 ("10s-pushed", 10.0, 3000, 0.05, {"n": 8, "seed": 22}, True))


def weight_names(policy: str, senses: int = 34, angles: int = 20) -> tuple[str, ...]:
    """Names of a Bob policy's weights (34 senses, 20 angles), for its walker.json."""
    sizes = (senses, *POLICIES[policy], angles)
    return tuple(f"w{k}" for k in range(sum((a + 1) * b for a, b in zip(sizes[:-1], sizes[1:]))))


# kind: (policy class, its gain names, its hand-set start, CMA-ES population, stages)
WALKERS = {"state": (FootPlacement, GAINS, START, 12, STAGES),
           "senses": (SenseWalker, SENSE_GAINS, SENSE_START, 12, SENSE_STAGES),
           **{policy: (walker, weight_names(policy), (0.0,) * len(weight_names(policy)), None, NEURAL_STAGES)
              for policy, walker in (("linear", LinearSenseWalker), ("mlp", NeuralSenseWalker))}}


def start_weights(kind: str, path: str | None) -> tuple[float, ...]:
    """A neural walker's first weights: a ``BSR/BobBipedPolicy-v0`` run folder's best (of the same
    policy), or 0 (the policy that holds the rest pose)."""
    if path is None:
        return WALKERS[kind][2]
    best = Path(path) / "best.json" if Path(path).is_dir() else Path(path)
    config = json.loads((best.parent / "config.json").read_text()) if (best.parent / "config.json").exists() else {}
    if config and (config.get("env_id") != "BSR/BobBipedPolicy-v0" or config.get("env_kwargs", {}).get("policy") != kind):
        raise ValueError(f"{best.parent} is a run of {config.get('env_id')} {config.get('env_kwargs')}, "
                         f"not of BSR/BobBipedPolicy-v0 with policy={kind!r}")
    x = [float(v) for v in json.loads(best.read_text())["x"]]
    if len(x) != len(WALKERS[kind][1]):
        raise ValueError(f"{best} holds {len(x)} weights; the {kind} walker takes {len(WALKERS[kind][1])}")
    return tuple(x)


def load_walker(path) -> tuple[str, list[float], bool | float, bool]:
    """A walker.json of this script: its kind, gains, lag and whether its senses are filtered.
    Raises ValueError naming the file and what is wrong with it."""
    try:
        walker = json.loads(Path(path).read_text())
        kind, lag = walker.get("kind", "state"), walker.get("lag", False)  # a bool, or a time constant (s)
        if not isinstance(lag, (bool, int, float)) or lag < 0:
            raise ValueError(f"lag must be true, false or a time constant of 0 s or more, got {lag!r}")
        gains = [float(walker["gains"][name]) for name in WALKERS[kind][1]]
        return kind, gains, lag, bool(walker.get("filtered", True))
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
        raise ValueError(f"{path} is not a walker.json of this script ({error!r})") from None


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walker", choices=sorted(WALKERS), default="state",
                        help="state: the state machine; senses: the foot-placement law over the senses; linear, mlp: "
                             "a neural policy over the senses (the last three always lagged)")
    parser.add_argument("--senses", action="store_true", help="the same as --walker senses")
    parser.add_argument("--out", default=None, help="a run folder (a kill resumes there; default runs/bob-walker, "
                                                    "runs/bob-sense-walker or runs/bob-<walker>-walker)")
    parser.add_argument("--workers", type=int, default=1, help="processes evaluating candidates")
    parser.add_argument("--lag", action="store_true", help="the sensor BSR's command lag in every stage")
    parser.add_argument("--no-lag", dest="no_lag", action="store_true",
                        help="every stage without the command lag (the control: what the lag costs)")
    parser.add_argument("--no-filter", dest="no_filter", action="store_true",
                        help="a walker of the senses reading them unfiltered (the control: what the filter costs)")
    parser.add_argument("--start", default=None, metavar="RUN_FOLDER",
                        help="a neural walker's first weights: this BSR/BobBipedPolicy-v0 run's best (same policy)")
    parser.add_argument("--resample", action="store_true",
                        help="pushed stages draw new pushes every generation (against overfitting a fixed set)")
    parser.add_argument("--long", action="store_true",
                        help="a last pushed stage at the held-out horizon: 20 s, pushes between 2 s and 15 s")
    parser.add_argument("--ease-lag", dest="ease_lag", action="store_true",
                        help="then 20 s pushed stages with the command lag brought in by steps: 2, 5, 10, 25, 50 ms")
    parser.add_argument("--held-out", dest="held", default=None, metavar="WALKER_JSON", help="only test this walker")
    parser.add_argument("--ship", default=None, metavar="WALKER_JSON",
                        help="ship this state walker (50 ms lag) as bsr_gym/pretrained/%s.json if it passes the robust bars"
                             % SHIPPED_AS)
    args = parser.parse_args()
    if args.ship is not None:
        try:
            raise SystemExit(ship(args.ship))
        except ValueError as error:
            parser.exit(2, f"bob_feedback_walker: {error}\n")
    if args.senses and args.walker not in ("state", "senses"):
        parser.exit(2, f"bob_feedback_walker: --senses is --walker senses; it cannot go with --walker {args.walker}\n")
    kind = "senses" if args.senses else args.walker
    if args.no_filter and kind == "state":
        parser.exit(2, "bob_feedback_walker: --no-filter is for a walker of the senses (--walker senses, linear or mlp)\n")
    if args.no_lag and args.lag:
        parser.exit(2, "bob_feedback_walker: give --lag or --no-lag, not both\n")
    if args.workers < 1:
        parser.exit(2, f"bob_feedback_walker: --workers must be 1 or more, got {args.workers}\n")
    if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        parser.exit(2, f"bob_feedback_walker: --out {args.out} is a file, not a run folder\n")
    if args.start is not None and kind not in ("linear", "mlp"):
        parser.exit(2, "bob_feedback_walker: --start seeds a neural walker; give it with --walker linear or mlp\n")
    env = _make_env()
    if args.held is not None:
        try:
            kind, gains, lag, filtered = load_walker(args.held)
        except ValueError as error:
            parser.exit(2, f"bob_feedback_walker: {error}\n")
    else:
        try:
            gains = start_weights(kind, args.start)
        except (OSError, ValueError, KeyError, TypeError) as error:
            parser.exit(2, f"bob_feedback_walker: --start {args.start} is not a BSR/BobBipedPolicy-v0 run folder "
                           f"(or its best.json) of this walker: {error}\n")
        folder = Path(args.out or {"state": "runs/bob-walker", "senses": "runs/bob-sense-walker"}.get(
            kind, f"runs/bob-{kind}-walker"))
        folder.mkdir(parents=True, exist_ok=True)
        record = {}
        import multiprocessing

        pool = multiprocessing.get_context("fork").Pool(args.workers) if args.workers > 1 else None
        stages = LAG_STAGES if kind == "state" and args.lag else WALKERS[kind][4]
        if args.no_lag:
            stages = NO_LAG_STAGES if kind == "state" else tuple((*stage[:5], False) for stage in stages)
        if args.long:
            stages = (*stages, (*LONG_STAGE, stages[-1][5]))
        if args.ease_lag:
            stages = (*stages, *EASED_LAG_STAGES)
        for stage in stages:
            (score, gains), seconds = search(env, gains, stage, folder, 1, pool, kind, not args.no_filter,
                                             args.resample)
            record[stage[0]] = {"fitness": score, "evaluations": stage[2], "seconds": round(seconds, 1)}
        lag, filtered = stages[-1][5], not args.no_filter
        write_atomic(folder / "walker.json", json.dumps({"kind": kind, "gains": dict(zip(WALKERS[kind][1], gains)),
                                                         "lag": lag, "filtered": filtered, "stages": record}, indent=1))
        print(f"gains: {folder / 'walker.json'}")
    held_out_test(env, lambda: walker_of(kind, gains, env, lag, filtered))


SHIPPED_AS = "bob-biped-foot-placement-robust"
# the command whose curriculum found the shipped walker (its stages are in its walker.json)
SEARCH = "python studies/bob_sensor_walker/bob_feedback_walker.py --no-lag --resample --long --ease-lag --workers 2"


def ship(path) -> int:
    """Ship the state walker of ``path`` (lagged by the sensor controller's 50 ms, as the
    ``foot-placement`` kind is) if it passes Bob's robust bars; 0 if shipped, 1 if not."""
    from bsr_gym import pretrained
    from bsr_gym.controllers.foot_placement import FootPlacement, FootPlacementGenome
    from bsr_gym.metrics import motion_report

    kind, gains, lag, _ = load_walker(path)
    if kind != "state" or lag not in (True, COMMAND_TAU):
        raise ValueError(f"{path} is a {kind} walker with lag {lag!r}; the foot-placement kind is the state walker "
                         f"under the sensor controller's {COMMAND_TAU * 1000:g} ms lag")
    x = FootPlacementGenome().encode(FootPlacement(dict(zip(GAINS, gains))))
    kwargs = {"controller": "foot-placement", "horizon": 20.0}
    checked = motion_report("BSR/BobBiped-v0", x, kwargs, bars="robust")
    print("\n".join(checked.lines()))
    if not checked.passed:
        print(f"{path}: does not pass Bob's robust bars; not shipped")
        return 1
    stages = json.loads(Path(path).read_text())["stages"]
    provenance = {"optimizer": "+".join("cmaes" for _ in stages), "seed": 1,
                  "budget": sum(stage_budget(name) for name in stages),
                  "evaluations": sum(stage["evaluations"] for stage in stages.values()),
                  "seconds": round(sum(stage.get("seconds", 0.0) for stage in stages.values()), 1),
                  "start_from": "the hand-set gains (bob_walkers.START)", "search": SEARCH,
                  "walker": f"studies/bob_sensor_walker/walkers/{Path(path).name}",
                  "stages": [{"name": name, **stage} for name, stage in stages.items()]}
    untimed = [name for name, stage in stages.items() if "seconds" not in stage]
    if untimed:
        provenance["seconds_of"] = f"the stages that recorded their time ({', '.join(untimed)}: a checkpoint taken during the run)"
    print("shipped", pretrained.save(SHIPPED_AS, "BSR/BobBiped-v0", kwargs, x, checked.fitness, provenance, checked,
                                     default=False, bars="robust"))
    return 0


def stage_budget(name: str) -> int:
    """The CMA-ES budget of the curriculum's stage ``name``."""
    return {stage[0]: stage[2] for stage in (*NO_LAG_STAGES, LONG_STAGE, *EASED_LAG_STAGES)}[name]


def held_out_test(env, new_policy) -> int:
    """Play a fresh ``new_policy()`` on each held-out flat scenario (20 s) and print whether it
    survived and its footfalls; the number that survived."""
    survived = 0
    for scenario in held_out("flat"):
        trajectory = env.play_policy(new_policy(), scenario)
        ok = not trajectory.fell and trajectory.steps == scenario.n_steps(env.n_steps, env.world.config.time_step)
        survived += ok
        print(f"{scenario.name}: {'survived' if ok else 'fell at %.2f s' % trajectory.times[-1]}, "
              f"{env.task.score(trajectory)[1]['forward_steps']:.0f} alternating forward footfalls", flush=True)
    print(f"survived {survived} of {len(held_out('flat'))} held-out flat scenarios")
    return survived


if __name__ == "__main__":
    main()
