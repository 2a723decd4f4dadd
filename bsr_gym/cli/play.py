"""bsr-gym replay, compose, robustness and plot: controllers played and runs drawn."""
from __future__ import annotations

import argparse
import os
from pathlib import Path

import gymnasium as gym

from bsr_gym.cli.common import check_output, frames_of, needs_viz, usage_error
from bsr_gym.envs import is_articulated
from bsr_gym.sources import controller_source, pretrained_segments


def _replay(args: argparse.Namespace) -> int:
    if args.gui and args.pretrained:
        return usage_error(f"--gui plays one controller: bsr-gym replay {args.source} --gui (without --pretrained)")
    try:  # what to play first, then where to write it: both before anything is simulated
        source = pretrained_segments(args.source) if args.pretrained else controller_source(args.source, args.env)
    except ValueError as error:
        return usage_error(str(error))
    if not (args.gui or args.no_video) and (problem := check_output(args.out, args.overwrite) or needs_viz()):
        return usage_error(problem)
    if args.pretrained:
        return _replay_pretrained(args, source)
    env_id, x, env_kwargs = source
    if args.gui:
        if not os.environ.get("DISPLAY"):
            return usage_error("--gui needs a display (DISPLAY is not set); omit it to write a video")
        env = gym.make(env_id, gui=True, **env_kwargs)
        env.reset(seed=0)
        print(f"fitness {env.step(x)[1]:.4f}")
        return 0
    from bsr_gym.metrics import motion_report

    report = motion_report(env_id, x, env_kwargs)
    print(f"{args.source} on {env_id}: fitness {report.fitness:.4f}")
    print("\n".join(report.lines()))
    if not args.no_video:
        from bsr_gym.render import write_video

        print(write_video(frames_of(env_id, x, **env_kwargs), args.out))
    return 0


def _replay_pretrained(args: argparse.Namespace, segments: list) -> int:
    """Play shipped controllers: their fitness, motion checks and (unless --no-video) a video."""
    from bsr_gym.metrics import motion_report

    frames = []
    for shipped in segments:
        report = motion_report(shipped.env_id, shipped.x, shipped.env_kwargs, shipped.bars)
        how = shipped.provenance
        print(f"{shipped.name} on {shipped.env_id}: fitness {report.fitness:.4f} (recorded {shipped.fitness:.4f}); "
              f"found by {how['optimizer']} seed {how['seed']} in {how['evaluations']:,} evaluations"
              + (f", starting from a seed imitating {how['seeded_from']}" if "seeded_from" in how else ""))
        print("\n".join(report.lines()))
        if not args.no_video:
            frames += frames_of(shipped.env_id, shipped.x, **shipped.env_kwargs)
    if frames:
        from bsr_gym.render import write_video

        print(write_video(frames, args.out))
    return 0


def _compose(args: argparse.Namespace) -> int:
    """Each run's best controller in turn, each starting where the previous one left the figure."""
    from bsr_gym.sources import EVALUATION_ONLY

    try:
        segments = [controller_source(run, None) for run in args.runs]
    except ValueError as error:
        return usage_error(str(error))
    if problem := check_output(args.out, args.overwrite) or needs_viz():
        return usage_error(problem)
    from bsr_gym.render import write_video
    # a prelude is a controller of the same figure and kind: compare what makes each env's figure
    figures = []
    for run, (env_id, _, env_kwargs) in zip(args.runs, segments):
        spec = gym.spec(env_id)
        if not is_articulated(env_id):
            return usage_error(f"{run} ({env_id}): compose plays articulated figures one after another; "
                                "mass-spring envs take no prelude")
        made = {**spec.kwargs, **env_kwargs}
        figures.append((made["character"], made.get("controller", "time"),
                        {k: v for k, v in env_kwargs.items() if k not in (*EVALUATION_ONLY, "prelude", "controller")}))
    if len({repr(f) for f in figures}) > 1:
        listed = "; ".join(f"{run}: {c} with the {k} controller" for run, (c, k, _) in zip(args.runs, figures))
        return usage_error(f"compose needs one figure and one controller kind throughout, got {listed}")
    frames, prelude = [], []
    for env_id, x, env_kwargs in segments:
        kwargs = {k: v for k, v in env_kwargs.items() if k != "prelude"}
        env = gym.make(env_id, render_mode="rgb_array_list", prelude=list(prelude), **kwargs)
        env.reset(seed=0)
        _, fitness, _, _, info = env.step(x)
        frames += env.render()
        print(f"{env_id}: fitness {fitness:.3f}")
        prelude.append(x)
        env.close()
    print(write_video(frames, args.out))
    return 0


def _robustness(args: argparse.Namespace) -> int:
    """A controller on the held-out scenario sets (bsr_gym.robustness): per scenario and in summary."""
    from bsr_gym.robustness import SETS, plot, robustness_report

    try:
        env_id, x, env_kwargs = controller_source(args.source, args.env)
    except ValueError as error:
        return usage_error(str(error))
    if not is_articulated(env_id):
        return usage_error(f"{env_id}: the held-out sets push and trip articulated figures; a mass-spring lattice has none")
    if args.plot and Path(args.plot).suffix.lower() != ".png":
        return usage_error(f"--plot must be a .png path, got {args.plot}")
    for set_name in SETS if args.set == "both" else (args.set,):
        report = robustness_report(env_id, x, env_kwargs, set_name)
        print(f"{args.source} on {env_id}, held-out {set_name} set ({len(report.results)} scenarios of 20 s):")
        print("\n".join(report.lines()))
        if args.plot:
            path = Path(args.plot)
            written = plot(report, path if args.set != "both" else path.with_name(f"{path.stem}-{set_name}{path.suffix}"))
            print(f"plot: {written}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    if problem := needs_viz():
        return usage_error(problem)
    from bsr_gym import optimizers
    from bsr_gym.optimizers import plots

    out = Path(args.out)
    runs = {Path(run).name: run for run in args.runs}
    try:
        for run in args.runs:
            optimizers.load_history(run)  # every run readable before a PNG is written
        out.mkdir(parents=True, exist_ok=True)
        written = [plots.best_so_far(runs, out / "best_so_far.png")]
        written += [plots.evaluations(run, out / f"evaluations_{name}.png", title=name) for name, run in runs.items()]
    except (ValueError, OSError) as error:
        return usage_error(str(error))
    print("\n".join(map(str, written)))
    return 0


