"""Replay a shipped controller: measure it against its bars, film it, and view it in 3D.

    python examples/06_replay_and_view.py --out runs/rex-walk [--controller rex-walk]

``pretrained.load(name)`` is a controller that ships with the package (``bsr-gym list`` prints
them) with the env and keywords it was found with. ``motion_report`` replays it and measures the
motion from the simulated state (distances, footfalls, falls) against its task's bars; an env
made with ``render_mode="rgb_array_list"`` keeps every frame of its last motion (headless,
PyBullet's CPU renderer); the viewer writes one offline HTML page to orbit, zoom and scrub.
"""
import argparse
from pathlib import Path

from bsr_gym import pretrained
from bsr_gym.metrics import motion_report
from bsr_gym.render import write_video
from bsr_gym.viewer import Segment, motion_scene, write_html


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="a folder for the GIF and the page")
    parser.add_argument("--controller", default="rex-walk", choices=pretrained.names())
    args = parser.parse_args()
    if Path(args.out).exists() and not Path(args.out).is_dir():
        parser.error(f"--out {args.out} is a file; give a folder")
    shipped = pretrained.load(args.controller)

    report = motion_report(shipped.env_id, shipped.x, shipped.env_kwargs)
    print(f"{args.controller} on {shipped.env_id}: fitness {report.fitness:.4f} (recorded {shipped.fitness:.4f})")
    print("\n".join(report.lines()))  # one line per bar: [x] passed

    env = shipped.make(render_mode="rgb_array_list")
    env.reset(seed=0)
    env.step(shipped.x)
    frames = env.render()  # every frame of the motion, 30 a second
    env.close()
    print(f"{len(frames)} frames -> {write_video(frames, args.out / f'{args.controller}.gif')}")

    scene = motion_scene([Segment(args.controller, shipped.env_id, shipped.x, shipped.env_kwargs)])
    print(f"3D page -> {write_html(scene, args.out / f'{args.controller}.html')}")


if __name__ == "__main__":
    main()
