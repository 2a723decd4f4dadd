"""The ``bsr-gym`` command: list, train, replay, plot, compose, studio, seed, robustness, bench, bench-opt.

Each command is a function of one module here (``info``, ``train``, ``play``, ``compare``); this module builds
the parser. Unknown envs, optimizers or options print the valid ones and exit with status 2.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings

from bsr_gym.cli.common import DEFAULT_BUDGET, DEFAULT_OPTIMIZER, OneLineParser, usage_error
from bsr_gym.engines import MissingEngine
from bsr_gym.cli import compare
from bsr_gym.cli.info import _bench, _list
from bsr_gym.cli.play import _compose, _plot, _replay, _robustness, _studio
from bsr_gym.cli.train import _seed, _train


def build_parser() -> argparse.ArgumentParser:
    import bsr_gym
    import bsr_gym.envs
    from bsr_gym import optimizers
    from bsr_gym.optimizers.evaluation import EXECUTORS

    envs = list(bsr_gym.ENV_SPECS)
    trainable = envs + list(bsr_gym.CONTROL_SPECS) + list(bsr_gym.envs.LATER_TWIN_SPECS) + list(bsr_gym.envs.POLICY_SPECS)
    parser = OneLineParser(prog="bsr-gym", description="Motion synthesis with BSR controllers.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    commands.add_parser("list", help="every env with its character, task and parameter counts").set_defaults(run=_list)

    train = commands.add_parser("train", help="search a controller for an env")
    train.add_argument("env", nargs="?", choices=trainable, metavar="ENV",
                       help=f"one of: {', '.join(envs)}; or a per-step twin (ppo, sac, td3): {', '.join(bsr_gym.CONTROL_SPECS)}, "
                            "each also at -v1 (its commands through a 50 ms lag)")
    train.add_argument("--optimizer", default=None, metavar="NAME",
                       help=f"one of: {', '.join(optimizers.available())} (default: {DEFAULT_OPTIMIZER})"
                       + ("" if "ppo" in optimizers.available() else "; ppo, sac, td3 with the rl extra"))
    train.add_argument("--budget", type=int, default=None, help=f"evaluations (default: {DEFAULT_BUDGET})")
    train.add_argument("--steps", type=int, default=None, help="budget in simulation steps instead (per-step twins: "
                       "default 1000 evaluation-equivalents)")
    train.add_argument("--seed", type=int, default=None, help="(default: 0)")
    train.add_argument("--workers", type=int, default=None, help="evaluation processes (default: all cores)")
    train.add_argument("--executor", default="process", choices=EXECUTORS)
    train.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    train.add_argument("--out", default=None, help="run folder (history, best, checkpoints)")
    train.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    train.add_argument("--checkpoint-every", type=int, default=500, help="evaluations between checkpoints (default: 500; a run also checkpoints when it ends)")
    train.add_argument("--x0", default=None, metavar="CONTROLLER", help="start from this controller (warm start): "
                       "a shipped controller's name, a run folder (its best) or a .json/.npy vector")
    train.add_argument("--policy", default=None, choices=("linear", "mlp"), help="search the weights of a neural "
                       "policy acting at every step of ENV's twin, instead of a BSR controller (neuroevolution: "
                       "on BSR/RexWalkPolicy-v0; twin keywords go in --env-kwarg twin_kwargs=...)")
    train.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE", help="optimizer hyperparameter")
    train.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE", help="gym.make keyword")
    train.add_argument("--no-media", action="store_true", help="skip the learning-curve PNG and GIF")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(run=_train)

    replay = commands.add_parser("replay", help="write a GIF/MP4 of a run's best controller or a per-step agent's "
                                               "final policy (or a vector file, or with --pretrained a shipped controller)")
    replay.add_argument("source", metavar="RUN_OR_VECTOR", help="a run folder (an agent's: its final policy) or "
                        "vector file; with --pretrained an env "
                        "id (BSR/RexWalk-v0), a shipped controller's name or a sequence (rex-walk-turn-walk)")
    replay.add_argument("--pretrained", action="store_true", help="play the controller shipped with the package, "
                        "with its motion checks")
    replay.add_argument("--no-video", action="store_true", help="only the fitness and checks")
    replay.add_argument("--metrics", action="store_true", help="also every motion metric measured (bsr_gym.metrics: "
                        "distances, turn, uprightness, footfalls, feet sliding along the ground, ...)")
    replay.add_argument("--env", choices=envs, metavar="ENV", help="the env of a vector file")
    replay.add_argument("--out", default=None, help="a .gif or .mp4 path (default: motion.gif, none with --html)")
    replay.add_argument("--html", default=None, metavar="HTML", help="also (or, without --out, instead) write the "
                        "motion as a self-contained 3D viewer page that opens offline in any browser")
    replay.add_argument("--gui", action="store_true", help="play in PyBullet's window instead (needs a display)")
    replay.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    replay.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE", help="gym.make keyword over "
                        "the controller's own, e.g. backend=pybullet to confirm a search made on another engine")
    replay.set_defaults(run=_replay)

    plot = commands.add_parser("plot", help="learning-curve PNGs of run folders")
    plot.add_argument("runs", nargs="+", metavar="RUN")
    plot.add_argument("--out", default=".", help="folder for the PNGs")
    plot.set_defaults(run=_plot)

    compose = commands.add_parser("compose", help="play the best controllers of several runs as one motion")
    compose.add_argument("runs", nargs="*", metavar="RUN", help="run folders or shipped controllers, in order "
                         "(e.g. walk, turn, walk)")
    compose.add_argument("--composition", default=None, metavar="JSON", help="a composition saved by the studio "
                         "(its controllers, instead of RUN ...; run folders named runs/NAME are read under --runs)")
    compose.add_argument("--runs", dest="runs_folder", default=None, metavar="DIR", help="the folder of the run folders a composition names")
    compose.add_argument("--out", default=None, help="a .gif or .mp4 path (default: composed.gif, none with --html)")
    compose.add_argument("--html", default=None, metavar="HTML", help="also (or, without --out, instead) write a "
                         "3D viewer page of the composition")
    compose.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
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

    studio = commands.add_parser("studio", help="a local web app: compose controllers on a timeline and watch "
                                 "them in 3D (the studio extra)")
    studio.add_argument("--runs", default=None, metavar="DIR", help="a folder of run folders to offer besides the "
                        "shipped controllers")
    studio.add_argument("--host", default="127.0.0.1", help="address to listen on (default: this machine only)")
    studio.add_argument("--port", type=int, default=8765, help="port (0: any free one)")
    studio.set_defaults(run=_studio)

    robust = commands.add_parser("robustness", help="play a controller on the held-out pushes and starts "
                                 "(20 s each): survived or fell, distance, drift, heading, footfalls")
    robust.add_argument("source", metavar="CONTROLLER", help="a shipped controller's name, a run folder (its best, "
                        "or a per-step agent's final policy), a neural policy's or a BSR controller's .json/.npy "
                        "vector (with --env, or a file naming its env)")
    robust.add_argument("--env", choices=envs, metavar="ENV", help="the env of a vector file")
    robust.add_argument("--set", choices=("flat", "bumpy", "both"), default="flat", help="which held-out set")
    robust.add_argument("--plot", default=None, metavar="PNG", help="also draw the paths and survival times")
    robust.set_defaults(run=_robustness)

    bench = commands.add_parser("bench", help="ms per evaluation and share of time outside stepSimulation")
    bench.add_argument("--env", action="append", choices=envs, metavar="ENV")
    bench.add_argument("--evaluations", type=int, default=10)
    bench.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE",
                       help="gym.make keyword, e.g. backend=numba")
    bench.set_defaults(run=_bench)
    compare.add_parser(commands)
    return parser


def _our_warnings_in_one_line(show):
    """``warnings.showwarning`` that prints bsr-gym's own notices (a skipped plug-in, the engine that
    runs a figure when PyBullet is missing) as one line each; the rest as ``show`` does."""
    from bsr_gym.engines import EngineWarning
    from bsr_gym.optimizers.base import PluginWarning

    def shown(message, category, filename, lineno, file=None, line=None) -> None:
        if issubclass(category, (PluginWarning, EngineWarning)):
            print(f"bsr-gym: warning: {message}", file=file or sys.stderr)
        else:
            show(message, category, filename, lineno, file, line)

    return shown


def main(argv: list[str] | None = None) -> int:
    warnings.showwarning = _our_warnings_in_one_line(warnings.showwarning)
    args = build_parser().parse_args(argv)
    if args.command == "train" and args.env is None and not args.resume:
        return usage_error("train needs ENV (or --resume --out RUN_FOLDER)")
    try:
        return args.run(args)
    except MissingEngine as error:  # a feature of an engine this installation lacks: one line, as bad input
        return usage_error(str(error))
    except BrokenPipeError:  # the reader left (bsr-gym list | head): stop quietly, as Python's docs advise
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # so the exit's flush cannot fail again
        return 1
    except (ValueError, OSError) as error:  # bad input the command did not catch itself: one line, never a traceback
        return usage_error(str(error))
    except KeyboardInterrupt:  # train says where its run resumes; any other command has nothing to keep
        print("bsr-gym: interrupted", file=sys.stderr)
        return 130


