"""The ``bsr-gym`` command: list, train, replay, plot, compose, bench.

Unknown envs, optimizers or options print the valid ones and exit with status 2.
"""
from __future__ import annotations

import argparse
import ast
import json
import os
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from bsr_gym.sources import controller_source, pretrained_segments, start_vector


def _key_values(pairs: list[str], flag: str) -> dict:
    """KEY=VALUE pairs, values read as Python literals where they parse."""
    parsed = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise SystemExit(_usage_error(f"{flag} expects KEY=VALUE, got {pair!r}"))
        try:
            parsed[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            parsed[key] = value
    return parsed


def _usage_error(message: str) -> int:
    print(f"bsr-gym: error: {message}", file=sys.stderr)
    return 2


def _list(args: argparse.Namespace) -> int:
    import bsr_gym

    print(f"{'env id':26s} {'character':16s} {'task':11s} {'controllers':12s} parameters")
    for env_id in bsr_gym.ENV_SPECS:
        env = gym.make(env_id).unwrapped
        kinds = getattr(env, "controller_kinds", ("time",))
        counts = []
        for kind in kinds:
            size = gym.make(env_id, controller=kind).unwrapped.genome.size if len(kinds) > 1 else env.genome.size
            counts.append(f"{kind}={size}")
        character = getattr(env, "character", None)
        name = character.name if character is not None else env.spec_data.name
        print(f"{env_id:26s} {name:16s} {env.task.name:11s} {','.join(kinds):12s} {' '.join(counts)}")
        env.close()
    print(f"\n{'per-step twin':33s} {'observation':>11s} {'action':>6s} {'control rate':>12s}")
    for env_id in bsr_gym.CONTROL_SPECS:
        env = gym.make(env_id).unwrapped
        print(f"{env_id:33s} {env.observation_space.shape[0]:11d} {env.action_space.shape[0]:6d} {env.control_rate:9.0f} Hz")
        env.close()
    return 0


def _train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    import bsr_gym
    import optimizers

    out = Path(args.out) if args.out else None
    hp, env_kwargs = _key_values(args.hp, "--hp"), _key_values(args.env_kwarg, "--env-kwarg")
    done = 0
    if args.resume:
        if out is None:
            return _usage_error("--resume needs --out RUN_FOLDER")
        try:
            folder = optimizers.RunFolder(out)
            config = folder.config
            done = folder.checkpoint()["done"] if folder.has_checkpoint else 0
        except (ValueError, OSError) as error:
            return _usage_error(f"cannot resume: {error}")
        args.env, args.optimizer, args.seed, args.budget = config["env_id"], config["optimizer"], config["seed"], config["budget"]
        args.steps = config.get("steps")
        hp, env_kwargs = config["hyperparameters"], config["env_kwargs"]
    elif args.x0 is not None:
        try:
            hp["x0"] = start_vector(args.x0, args.env, env_kwargs).tolist()
        except ValueError as error:
            return _usage_error(f"--x0: {error}")
    in_steps = args.steps is not None or args.env in bsr_gym.CONTROL_SPECS
    bar = tqdm(total=args.steps if in_steps else args.budget, initial=done, unit="step" if in_steps else "eval",
               dynamic_ncols=True, disable=args.quiet, desc=f"{args.env} {args.optimizer}")

    def report(opt, history) -> None:
        bar.update((int(history["steps"][-1]) if in_steps else len(history)) - bar.n)
        bar.set_postfix(best=f"{history['best'][-1]:.4f}")

    start = time.perf_counter()
    try:
        result = optimizers.optimize(
            args.env, args.optimizer, budget=None if args.steps and not args.resume else args.budget, steps=args.steps,
            seed=args.seed, workers=args.workers,
            executor=args.executor, address=args.address, callback=report, out=out, resume=args.resume,
            checkpoint_every=args.checkpoint_every, env_kwargs=env_kwargs or None, **hp)
    except (ValueError, OSError) as error:
        bar.close()
        return _usage_error(str(error))
    except KeyboardInterrupt:
        bar.close()
        where = f"; it resumes from its last checkpoint with: bsr-gym train --resume --out {out}" if out else \
            " (no --out: nothing was saved)"
        print(f"bsr-gym: interrupted{where}", file=sys.stderr)
        return 130
    bar.close()
    unit = "episodes" if result.best_x is None else "evaluations"
    print(f"best fitness {result.best_fitness:.4f} after {len(result.history)} {unit} in "
          f"{time.perf_counter() - start:.1f} s ({result.retried} re-run after a worker died)")
    if out is not None:
        print(f"run folder: {out}/ ({', '.join(sorted(path.name for path in out.iterdir()))})")
        if not args.no_media:
            _media(out, result)
    return 0


def _media(out: Path, result) -> None:
    """The learning curve and a GIF of the best motion, when the `viz` extra is installed."""
    try:
        from optimizers import plots
        from bsr_gym.render import write_video
    except ImportError:
        return
    try:
        plots.evaluations(result.history, out / "learning_curve.png", title=f"{result.env_id}, {result.optimizer}")
        if result.best_x is None:  # a per-step agent: its controller is policy.zip
            print(f"learning curve: {out / 'learning_curve.png'}\npolicy: {out / 'policy.zip'}")
            return
        import optimizers

        frames = _frames(result.env_id, result.best_x, **optimizers.RunFolder(out).config.get("env_kwargs", {}))
        print(f"learning curve: {out / 'learning_curve.png'}\nbest motion: {write_video(frames, out / 'best.gif')}")
    except ImportError as error:
        print(f"(no plot or GIF: {error}; pip install 'bsr-gym[viz]')")


def _frames(env_id: str, x, **env_kwargs) -> list[np.ndarray]:
    """Frames of one evaluation of ``x`` (env keywords as the run used them)."""
    env = gym.make(env_id, render_mode="rgb_array_list", **env_kwargs)
    env.reset(seed=0)
    env.step(np.asarray(x, float))
    frames = env.render()
    env.close()
    return frames


def _replay(args: argparse.Namespace) -> int:
    if args.pretrained:
        return _replay_pretrained(args)
    try:
        env_id, x, env_kwargs = controller_source(args.source, args.env)
    except ValueError as error:
        return _usage_error(str(error))
    if args.gui:
        if not os.environ.get("DISPLAY"):
            return _usage_error("--gui needs a display (DISPLAY is not set); omit it to write a video")
        env = gym.make(env_id, gui=True, **env_kwargs)
        env.reset(seed=0)
        print(f"fitness {env.step(x)[1]:.4f}")
        return 0
    from bsr_gym.render import write_video

    frames = _frames(env_id, x, **env_kwargs)
    print(write_video(frames, args.out))
    return 0


def _replay_pretrained(args: argparse.Namespace) -> int:
    """Play shipped controllers: their fitness, motion checks and (unless --no-video) a video."""
    try:
        segments = pretrained_segments(args.source)
    except ValueError as error:
        return _usage_error(str(error))
    from bsr_gym.metrics import motion_report

    frames = []
    for shipped in segments:
        report = motion_report(shipped.env_id, shipped.x, shipped.env_kwargs)
        how = shipped.provenance
        print(f"{shipped.name} on {shipped.env_id}: fitness {report.fitness:.4f} (recorded {shipped.fitness:.4f}); "
              f"found by {how['optimizer']} seed {how['seed']} in {how['evaluations']:,} evaluations"
              + (f", starting from a seed imitating {how['seeded_from']}" if "seeded_from" in how else ""))
        print("\n".join(report.lines()))
        if not args.no_video:
            frames += _frames(shipped.env_id, shipped.x, **shipped.env_kwargs)
    if frames:
        from bsr_gym.render import write_video

        print(write_video(frames, args.out))
    return 0


def _plot(args: argparse.Namespace) -> int:
    from optimizers import plots

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = {Path(run).name: run for run in args.runs}
    try:
        written = [plots.best_so_far(runs, out / "best_so_far.png")]
        written += [plots.evaluations(run, out / f"evaluations_{name}.png", title=name) for name, run in runs.items()]
    except ValueError as error:
        return _usage_error(str(error))
    print("\n".join(map(str, written)))
    return 0


def _compose(args: argparse.Namespace) -> int:
    """Each run's best controller in turn, each starting where the previous one left the figure."""
    from bsr_gym.render import write_video

    frames, prelude = [], []
    try:
        segments = [controller_source(run, None) for run in args.runs]
    except ValueError as error:
        return _usage_error(str(error))
    for env_id, x, _ in segments:
        env = gym.make(env_id, render_mode="rgb_array_list", prelude=list(prelude))
        env.reset(seed=0)
        _, fitness, _, _, info = env.step(x)
        frames += env.render()
        print(f"{env_id}: fitness {fitness:.3f}")
        prelude.append(x)
        env.close()
    print(write_video(frames, args.out))
    return 0


def _seed(args: argparse.Namespace) -> int:
    """A sensor-BSR seed imitating a time-based controller (optimizers.seeding), for train --x0."""
    from optimizers.seeding import seed_from_time

    env_kwargs = _key_values(args.env_kwarg, "--env-kwarg")
    if env_kwargs.get("controller", "sensor") != "sensor":
        return _usage_error("seed makes a sensor controller; leave out --env-kwarg controller=...")
    try:
        teacher = start_vector(args.teacher, args.env, {**env_kwargs, "controller": "time"})
        seed = seed_from_time(args.env, teacher, env_kwargs, args.max_evaluations,
                              progress=None if args.quiet else print)
    except ValueError as error:
        return _usage_error(str(error))
    # an env whose default controller is time-based (Rex) is searched with controller=sensor
    flag = "" if gym.make(args.env).unwrapped.controller_kind == "sensor" else " --env-kwarg controller=sensor"
    out = Path(args.out)
    out.write_text(json.dumps({"env_id": args.env, "env_kwargs": env_kwargs, "from": args.teacher, **seed.as_dict()},
                              indent=1))
    print("\n".join(seed.describe()))
    print(f"seed fitness {seed.fitness:.4f} after {seed.evaluations} evaluations in {seed.seconds:.1f} s: {out}\n"
          f"search on from it: bsr-gym train {args.env}{flag} --optimizer sphc --x0 {out} --hp initial=100")
    return 0


def _robustness(args: argparse.Namespace) -> int:
    """A controller on the held-out scenario sets (bsr_gym.robustness): per scenario and in summary."""
    from bsr_gym.robustness import SETS, plot, robustness_report

    try:
        env_id, x, env_kwargs = controller_source(args.source, args.env)
    except ValueError as error:
        return _usage_error(str(error))
    if not hasattr(gym.make(env_id).unwrapped, "character"):
        return _usage_error(f"{env_id}: the held-out sets push and trip articulated figures; Mr. Jello has none")
    if args.plot and Path(args.plot).suffix.lower() != ".png":
        return _usage_error(f"--plot must be a .png path, got {args.plot}")
    for set_name in SETS if args.set == "both" else (args.set,):
        report = robustness_report(env_id, x, env_kwargs, set_name)
        print(f"{args.source} on {env_id}, held-out {set_name} set ({len(report.results)} scenarios of 20 s):")
        print("\n".join(report.lines()))
        if args.plot:
            path = Path(args.plot)
            written = plot(report, path if args.set != "both" else path.with_name(f"{path.stem}-{set_name}{path.suffix}"))
            print(f"plot: {written}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    import bsr_gym
    from bsr_gym.benchmark import bench_envs

    print(f"{'env':26s} {'ms/eval':>8s} {'ms in step':>10s} {'outside step':>13s}   (random controllers)")
    for env_id, ms, step_ms, outside in bench_envs(args.env or list(bsr_gym.ENV_SPECS), args.evaluations):
        print(f"{env_id:26s} {ms:8.1f} {step_ms:10.1f} {outside:12.0%}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    import bsr_gym
    import optimizers
    from optimizers.evaluation import EXECUTORS

    envs = list(bsr_gym.ENV_SPECS)
    trainable = envs + list(bsr_gym.CONTROL_SPECS)
    parser = argparse.ArgumentParser(prog="bsr-gym", description="Motion synthesis with BSR controllers.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    commands.add_parser("list", help="every env with its character, task and parameter counts").set_defaults(run=_list)

    train = commands.add_parser("train", help="search a controller for an env")
    train.add_argument("env", nargs="?", choices=trainable, metavar="ENV",
                       help=f"one of: {', '.join(envs)}; or a per-step twin (ppo, sac, td3): {', '.join(bsr_gym.CONTROL_SPECS)}")
    train.add_argument("--optimizer", default="sphc-random", choices=optimizers.available(), metavar="NAME",
                       help=f"one of: {', '.join(optimizers.available())}")
    train.add_argument("--budget", type=int, default=1000, help="evaluations")
    train.add_argument("--steps", type=int, default=None, help="budget in simulation steps instead (per-step twins: "
                       "default 1000 evaluation-equivalents)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--workers", type=int, default=None, help="evaluation processes (default: all cores)")
    train.add_argument("--executor", default="process", choices=EXECUTORS)
    train.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    train.add_argument("--out", default=None, help="run folder (history, best, checkpoints)")
    train.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    train.add_argument("--checkpoint-every", type=int, default=500, help="evaluations between checkpoints")
    train.add_argument("--x0", default=None, metavar="CONTROLLER", help="start from this controller (warm start): "
                       "a shipped controller's name, a run folder (its best) or a .json/.npy vector")
    train.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE", help="optimizer hyperparameter")
    train.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE", help="gym.make keyword")
    train.add_argument("--no-media", action="store_true", help="skip the learning-curve PNG and GIF")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(run=_train)

    replay = commands.add_parser("replay", help="write a GIF/MP4 of a run's best controller (or a vector file, "
                                               "or with --pretrained a shipped controller)")
    replay.add_argument("source", metavar="RUN_OR_VECTOR", help="a run folder or vector file; with --pretrained an env "
                        "id (BSR/RexWalk-v0), a shipped controller's name or a sequence (rex-walk-turn-walk)")
    replay.add_argument("--pretrained", action="store_true", help="play the controller shipped with the package, "
                        "with its motion checks")
    replay.add_argument("--no-video", action="store_true", help="with --pretrained: only the fitness and checks")
    replay.add_argument("--env", choices=envs, metavar="ENV", help="the env of a vector file")
    replay.add_argument("--out", default="motion.gif", help="a .gif or .mp4 path")
    replay.add_argument("--gui", action="store_true", help="play in PyBullet's window instead (needs a display)")
    replay.set_defaults(run=_replay)

    plot = commands.add_parser("plot", help="learning-curve PNGs of run folders")
    plot.add_argument("runs", nargs="+", metavar="RUN")
    plot.add_argument("--out", default=".", help="folder for the PNGs")
    plot.set_defaults(run=_plot)

    compose = commands.add_parser("compose", help="play the best controllers of several runs as one motion")
    compose.add_argument("runs", nargs="+", metavar="RUN", help="run folders, in order (e.g. walk, turn, walk)")
    compose.add_argument("--out", default="composed.gif")
    compose.set_defaults(run=_compose)

    seed = commands.add_parser("seed", help="a sensor controller imitating a time-based one, to start a search from")
    seed.add_argument("env", choices=envs, metavar="ENV", help="an env with a sensor controller (BSR/BobBiped-v0)")
    seed.add_argument("--from", dest="teacher", required=True, metavar="CONTROLLER", help="the time-based controller: a "
                      "shipped controller's name (bob-biped-time), a run folder or a .json/.npy vector")
    seed.add_argument("--max-evaluations", type=int, default=3000, help="budget of the greedy search for stimuli")
    seed.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE", help="gym.make keyword")
    seed.add_argument("--out", default="seed.json", help="the seed, for train --x0")
    seed.add_argument("--quiet", action="store_true")
    seed.set_defaults(run=_seed)

    robust = commands.add_parser("robustness", help="play a controller on the held-out pushes and starts "
                                 "(20 s each): survived or fell, distance, drift, heading, footfalls")
    robust.add_argument("source", metavar="CONTROLLER", help="a shipped controller's name, a run folder or a "
                        ".json/.npy vector (with --env)")
    robust.add_argument("--env", choices=envs, metavar="ENV", help="the env of a vector file")
    robust.add_argument("--set", choices=("flat", "bumpy", "both"), default="flat", help="which held-out set")
    robust.add_argument("--plot", default=None, metavar="PNG", help="also draw the paths and survival times")
    robust.set_defaults(run=_robustness)

    bench = commands.add_parser("bench", help="ms per evaluation and share of time outside stepSimulation")
    bench.add_argument("--env", action="append", choices=envs, metavar="ENV")
    bench.add_argument("--evaluations", type=int, default=10)
    bench.set_defaults(run=_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "train" and args.env is None and not args.resume:
        return _usage_error("train needs ENV (or --resume --out RUN_FOLDER)")
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
