"""A figure of your own from a character file: a three-legged stool that learns to walk.

    python examples/05_a_figure_from_a_file.py --out runs/stool [--budget 200]

Every figure is a file (docs/characters.md): rods hung from their parents by two-angle joints
(this one), a mass-spring lattice, or a URDF robot. ``character=`` gives it to any task it fits;
here Rex's walk. A mistake in the file is refused before anything is built, naming the field.
"""
import argparse
import json
from pathlib import Path

import gymnasium as gym

import bsr_gym  # noqa: F401  (registers the BSR/* ids)
from bsr_gym import optimizers


def leg(side: str, x: float, y: float) -> list[dict]:
    """A thigh hung from the seat and a shin ending in a foot (a contact sphere at its end)."""
    return [{"name": f"{side}_thigh", "parent": "seat", "start": [x, y, 0.42], "end": [x, y, 0.22], "mass": 0.5,
             "max_torque": 15.0},
            {"name": f"{side}_shin", "parent": f"{side}_thigh", "start": [x, y, 0.22], "end": [x, y, 0.02], "mass": 0.3,
             "max_torque": 10.0, "contacts": [1.0], "feet": [1.0]}]


STOOL = {"format": "bsr-gym-character", "version": 1, "kind": "articulated", "name": "Stool",
         "rods": [{"name": "seat", "parent": None, "start": [0.15, 0.0, 0.42], "end": [-0.15, 0.0, 0.42], "mass": 3.0,
                   "radius": 0.06},
                  *leg("front", 0.15, 0.0), *leg("left", -0.15, 0.12), *leg("right", -0.15, -0.12)]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="a folder for the character file and the run")
    parser.add_argument("--budget", type=int, default=200, help="evaluations")
    args = parser.parse_args()
    if args.budget < 1:
        parser.error(f"--budget must be at least 1, got {args.budget}")
    if Path(args.out).exists() and not Path(args.out).is_dir():
        parser.error(f"--out {args.out} is a file; give a folder")
    args.out.mkdir(parents=True, exist_ok=True)
    character = args.out / "stool.json"
    character.write_text(json.dumps(STOOL, indent=1))

    env = gym.make("BSR/RexWalk-v0", character=str(character))
    print(f"{env.unwrapped.character.name}: {len(env.unwrapped.character.angle_limits)} joint angles, "
          f"a controller of {env.action_space.shape[0]} parameters")
    env.close()
    result = optimizers.optimize("BSR/RexWalk-v0", "shc", budget=args.budget, seed=0,
                                 env_kwargs={"character": str(character)}, out=args.out / "run")
    print(f"best fitness {result.best_fitness:.3f} after {args.budget} evaluations: "
          f"{result.best_info['forward']:.2f} m forward, {result.best_info['sideways']:.2f} m sideways")
    print(f"replay it: bsr-gym replay {args.out / 'run'}")


if __name__ == "__main__":
    main()
