"""bsr-gym replay, compose, robustness and plot: controllers played and runs drawn."""
from __future__ import annotations

import argparse
import os
from pathlib import Path

import gymnasium as gym

from bsr_gym.cli.common import check_output, frames_of, key_values, needs_viz, usage_error
from bsr_gym.envs import is_articulated
from bsr_gym.sources import agent_run, check_composable, controller_source, pretrained_segments


def _outputs(args: argparse.Namespace, default_video: str) -> tuple[str | None, str | None, str | None]:
    """(video path, page path, why not): the video is ``--out``, or the default unless ``--html``
    or ``--no-video`` is given; both are checked before anything is simulated."""
    video = None if getattr(args, "no_video", False) else args.out or (None if args.html else default_video)
    problem = None
    if video is not None:
        problem = check_output(video, args.overwrite) or needs_viz()
    if problem is None and args.html is not None:
        problem = check_output(args.html, args.overwrite, (".html", ".htm"), "--html")
    return video, args.html, problem


def _write_page(segments: list, html: str, own_prelude: bool) -> None:
    from bsr_gym.viewer import motion_scene, write_html

    print(f"viewer: {write_html(motion_scene(segments, own_prelude=own_prelude), html)}")


def _replay(args: argparse.Namespace) -> int:
    if args.gui and args.pretrained:
        return usage_error(f"--gui plays one controller: bsr-gym replay {args.source} --gui (without --pretrained)")
    if not args.pretrained and (folder := agent_run(args.source)) is not None:
        return _replay_agent(args, folder)
    try:  # what to play first, then where to write it: both before anything is simulated
        source = pretrained_segments(args.source) if args.pretrained else controller_source(args.source, args.env)
    except ValueError as error:
        return usage_error(str(error))
    video, html, problem = (None, None, None) if args.gui else _outputs(args, "motion.gif")
    if problem is None and html is not None:
        from bsr_gym.viewer.scene import unviewable

        problem = next(filter(None, (unviewable(s.env_id) for s in source)), None) if args.pretrained else \
            unviewable(source[0])
    if problem:
        return usage_error(problem)
    if args.pretrained:
        if args.env_kwarg:
            return usage_error("--env-kwarg plays a run's or a file's controller with other keywords; a shipped "
                               "controller plays as it was recorded (its variants: bsr-gym list)")
        return _replay_pretrained(args, source, video, html)
    env_id, x, env_kwargs = source
    if overrides := key_values(args.env_kwarg, "--env-kwarg"):
        from bsr_gym.optimizers.driver import make_probe

        env_kwargs = {**env_kwargs, **overrides}
        make_probe(env_id, env_kwargs).close()  # a keyword the env does not take: one line, before anything plays
        env_id_shown = f"{env_id} ({', '.join(f'{k}={v!r}' for k, v in overrides.items())})"
    else:
        env_id_shown = env_id
    if args.gui:
        if not os.environ.get("DISPLAY"):
            return usage_error("--gui needs a display (DISPLAY is not set); omit it to write a video")
        env = gym.make(env_id, gui=True, **env_kwargs)
        env.reset(seed=0)
        print(f"fitness {env.step(x)[1]:.4f}")
        return 0
    from bsr_gym.metrics import motion_report

    report = motion_report(env_id, x, env_kwargs)
    print(f"{args.source} on {env_id_shown}: fitness {report.fitness:.4f}")
    if report.checks:
        print("\n".join(report.lines()))
    if args.metrics:
        print("\n".join(report.metric_lines()))
    if video:
        from bsr_gym.render import write_video

        print(write_video(frames_of(env_id, x, **env_kwargs), video))
    if html:
        from bsr_gym.viewer.scene import Segment

        _write_page([Segment(args.source, env_id, x, env_kwargs)], html, own_prelude=True)
    return 0


def _agent_problem(folder: Path, env: str | None) -> str | None:
    """Why a per-step agent's run cannot be played: another ``--env``, or no final policy yet; or None."""
    from bsr_gym import optimizers

    env_id = optimizers.RunFolder(folder).config["env_id"]
    if env not in (None, env_id):
        return f"{folder} is a run on {env_id}, not on --env {env}"
    if not (folder / "policy.zip").is_file():
        return f"{folder} has no final policy yet (policy.zip): bsr-gym train --resume --out {folder} learns on to its budget"
    return None


def _replay_agent(args: argparse.Namespace, folder: Path) -> int:
    """Play a per-step agent's final policy deterministically on its twin: its return, metrics, a video."""
    from bsr_gym import optimizers

    config = optimizers.RunFolder(folder).config
    if args.env_kwarg:
        return usage_error(f"{folder} holds {config['optimizer']}'s policy for {config['env_id']}, which plays on the "
                           "twin it learned on: --env-kwarg is for controller vectors")
    if args.gui or args.html:
        return usage_error(f"{folder} holds {config['optimizer']}'s policy for {config['env_id']}: --gui and --html play "
                           "controller vectors; a policy plays into a video (--out) or with --no-video")
    problem = _agent_problem(folder, args.env)
    if problem is None:
        video, _, problem = _outputs(args, "motion.gif")
    if problem:
        return usage_error(problem)
    from bsr_gym.metrics import MotionReport
    from bsr_gym.optimizers.agents.twin_episodes import policy_episode

    episode = policy_episode(folder, render=video is not None)
    print(f"{args.source} ({episode.optimizer}'s final policy, acting deterministically) on {episode.env_id}: "
          f"return {episode.episode_return:.4f}")
    if args.metrics:
        print("\n".join(MotionReport(episode.env_id, episode.episode_return, episode.metrics).metric_lines()))
    if video:
        from bsr_gym.render import write_video

        print(write_video(episode.frames, video, fps=episode.fps))
    return 0


def _replay_pretrained(args: argparse.Namespace, segments: list, video: str | None, html: str | None) -> int:
    """Play shipped controllers: their fitness, motion checks and a video or viewer page."""
    from bsr_gym.metrics import motion_report

    from bsr_gym.pretrained import on_this_install

    frames, playable = [], []
    for shipped in segments:  # each on the engine it was found on, or its variant for the engine at hand: said first
        shipped, note = on_this_install(shipped)
        if note:
            print(note)
        playable.append(shipped)
    segments = playable
    for shipped in segments:
        report = motion_report(shipped.env_id, shipped.x, shipped.env_kwargs, shipped.bars)
        how = shipped.provenance
        print(f"{shipped.name} on {shipped.env_id}: fitness {report.fitness:.4f} (recorded {shipped.fitness:.4f}); "
              f"found by {how['optimizer']} seed {how['seed']} in {how['evaluations']:,} evaluations"
              + (f", starting from a seed imitating {how['seeded_from']}" if "seeded_from" in how else ""))
        print("\n".join(report.lines()))
        if args.metrics:
            print("\n".join(report.metric_lines()))
        if video:
            frames += frames_of(shipped.env_id, shipped.x, **shipped.env_kwargs)
    if frames:
        from bsr_gym.render import write_video

        print(write_video(frames, video))
    if html:
        from bsr_gym.viewer.scene import Segment

        _write_page([Segment(s.name, s.env_id, s.x, s.env_kwargs) for s in segments], html, own_prelude=True)
    return 0


def _composition(args: argparse.Namespace) -> tuple[list[str], list]:
    """The controllers to compose (names as given, (env id, vector, kwargs) each), or a ValueError."""
    if bool(args.runs) == bool(args.composition):
        raise ValueError("compose needs RUN ... or --composition FILE (one of the two)")
    if args.runs:
        return args.runs, [controller_source(run, None) for run in args.runs]
    from bsr_gym.viewer.studio import Library, StudioError, read_composition

    from bsr_gym.inputs import read_json

    try:
        names = read_composition(read_json(args.composition, "composition file"))
    except ValueError as error:
        raise ValueError(f"--composition {args.composition}: {error}") from None
    library = Library(Path(args.runs_folder) if args.runs_folder else None)
    try:
        return names, [library.resolve(name) for name in names]
    except StudioError as error:
        raise ValueError(f"--composition {args.composition}: {error}") from None


def _compose(args: argparse.Namespace) -> int:
    """Each controller in turn, each starting where the previous one left the figure."""
    try:
        names, segments = _composition(args)
    except ValueError as error:
        return usage_error(str(error))
    video, html, problem = _outputs(args, "composed.gif")
    if problem:
        return usage_error(problem)
    try:
        check_composable(names, segments)
    except ValueError as error:
        return usage_error(str(error))
    prelude = []
    frames = []
    for env_id, x, env_kwargs in segments:
        kwargs = {k: v for k, v in env_kwargs.items() if k != "prelude"}
        env = gym.make(env_id, render_mode="rgb_array_list" if video else None, prelude=list(prelude), **kwargs)
        env.reset(seed=0)
        _, fitness, _, _, info = env.step(x)
        if video:
            frames += env.render()
        print(f"{env_id}: fitness {fitness:.6f}")
        prelude.append(x)
        env.close()
    if video:
        from bsr_gym.render import write_video

        print(write_video(frames, video))
    if html:
        from bsr_gym.viewer.scene import Segment

        _write_page([Segment(n, *s) for n, s in zip(names, segments)], html, own_prelude=False)
    return 0


def _studio(args: argparse.Namespace) -> int:
    """Serve the studio (bsr_gym.viewer.studio) until Ctrl-C."""
    from importlib.util import find_spec

    from bsr_gym.engines import HAS_PYBULLET

    # extra -> what it brings, for each the studio lacks: all of them in one piece of advice
    lacking = {extra: what for extra, what, here in (
        ("studio", "the studio extra (flask)", find_spec("flask") is not None),
        ("pybullet", "PyBullet (its viewer reads motions off it)", HAS_PYBULLET)) if not here}
    if lacking:
        return usage_error(f"the studio needs {' and '.join(lacking.values())}: "
                           f"pip install 'bsr-gym[{','.join(lacking)}]'")
    if args.runs is not None and not Path(args.runs).is_dir():
        return usage_error(f"--runs {args.runs} is not a folder")
    if not 0 <= args.port <= 65535:
        return usage_error(f"--port must be in 0-65535, got {args.port}")
    import socket

    from bsr_gym.viewer.studio import serve

    try:  # werkzeug would print its own lines and exit 1: ask the system first
        with socket.create_server((args.host, args.port)):
            pass
    except OSError as error:
        return usage_error(f"cannot listen on {args.host}:{args.port} ({error.strerror or error})")
    serve(Path(args.runs) if args.runs else None, args.host, args.port)
    return 0


def _robustness(args: argparse.Namespace) -> int:
    """A controller on the held-out scenario sets (bsr_gym.robustness): per scenario and in summary."""
    from bsr_gym import optimizers
    from bsr_gym.robustness import SETS, agent_robustness_report, plot, robustness_report

    folder = agent_run(args.source)
    if folder is not None:  # a per-step agent's final policy, through its run's twin
        env_id, problem = optimizers.RunFolder(folder).config["env_id"], _agent_problem(folder, args.env)
        if problem:
            return usage_error(problem)

        def report_of(set_name: str):
            return agent_robustness_report(folder, set_name)
    else:
        try:
            env_id, x, env_kwargs = controller_source(args.source, args.env)
        except ValueError as error:
            return usage_error(str(error))

        def report_of(set_name: str):
            return robustness_report(env_id, x, env_kwargs, set_name)
    if not is_articulated(gym.spec(env_id).kwargs.get("twin", env_id)):  # a neural policy's env: its twin's figure
        return usage_error(f"{env_id}: the held-out sets push and trip articulated figures; a mass-spring lattice has none")
    if args.plot and Path(args.plot).suffix.lower() != ".png":
        return usage_error(f"--plot must be a .png path, got {args.plot}")
    for set_name in SETS if args.set == "both" else (args.set,):
        report = report_of(set_name)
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


