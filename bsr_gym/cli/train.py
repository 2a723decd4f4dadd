"""bsr-gym train and seed: searches, and the seeds they start from."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym

from bsr_gym.cli.common import DEFAULT_BUDGET, DEFAULT_OPTIMIZER, Progress, frames_of, key_values, usage_error
from bsr_gym.engines import MissingEngine
from bsr_gym.inputs import env_keywords, registered_env
from bsr_gym.sources import start_vector


def _train(args: argparse.Namespace) -> int:
    import bsr_gym
    import bsr_gym.envs
    from bsr_gym import optimizers
    out = Path(args.out) if args.out else None
    hp, env_kwargs = key_values(args.hp, "--hp"), key_values(args.env_kwarg, "--env-kwarg")
    done = 0
    if args.resume:
        if out is None:
            return usage_error("--resume needs --out RUN_FOLDER")
        try:
            folder = optimizers.RunFolder(out)
            config = folder.config
            done = folder.checkpoint()["done"] if folder.has_checkpoint else 0
        except (ValueError, OSError) as error:
            return usage_error(f"cannot resume: {error}")
        saved = {"ENV": config.get("env_id"), "--optimizer": config.get("optimizer"), "--seed": config.get("seed"),
                 "--budget": config.get("budget"), "--steps": config.get("steps"),
                 "--hp": config.get("hyperparameters"), "--env-kwarg": config.get("env_kwargs")}
        asked = {"ENV": args.env, "--optimizer": args.optimizer, "--seed": args.seed, "--budget": args.budget,
                 "--steps": args.steps, "--hp": hp or None, "--env-kwarg": env_kwargs or None}
        if clash := [k for k, v in asked.items() if v is not None and v != saved[k]]:
            return usage_error(f"cannot resume {out}: it runs " + ", ".join(f"{k} {saved[k]!r}, not {asked[k]!r}"
                                                                           for k in clash)
                               + "; leave these out to resume it, or start the new run in another folder")
        args.env, args.optimizer, args.seed, args.budget = config["env_id"], config["optimizer"], config["seed"], config["budget"]
        args.steps = config.get("steps")
        hp, env_kwargs = config["hyperparameters"], config["env_kwargs"]
        try:
            registered_env(args.env, f"{out / 'config.json'}: field 'env_id'")
            env_keywords(env_kwargs, args.env, str(out / "config.json"))
        except ValueError as error:
            return usage_error(f"cannot resume: {error}")
    else:
        args.optimizer = args.optimizer or DEFAULT_OPTIMIZER
        args.seed = 0 if args.seed is None else args.seed
        if args.policy is not None:  # neuroevolution: the policy's weights, searched on the policy-search env
            if args.optimizer in ("ppo", "sac", "td3"):
                return usage_error(f"--policy is for searches; {args.optimizer} brings its own policy network")
            try:
                args.env = bsr_gym.envs.policy_env(args.env)
            except ValueError as error:
                return usage_error(str(error))
            env_kwargs = {"policy": args.policy, **env_kwargs}
        if args.steps is not None and args.budget is not None:
            return usage_error("give --budget (evaluations) or --steps (simulation steps), not both")
        if args.steps is None and args.budget is None:
            args.budget = DEFAULT_BUDGET
        if args.x0 is not None:
            try:
                hp["x0"] = start_vector(args.x0, args.env, env_kwargs).tolist()
            except ValueError as error:
                return usage_error(f"--x0: {error}")
    in_steps = args.steps is not None or bsr_gym.envs.is_twin(args.env)
    progress = Progress(args.steps if in_steps else args.budget, done, "step" if in_steps else "eval",
                        f"{args.env} {args.optimizer}", args.quiet)

    def report(opt, history) -> None:
        progress.update(int(history["steps"][-1]) if in_steps else len(history), float(history["best"][-1]))

    start = time.perf_counter()
    try:
        result = optimizers.optimize(
            args.env, args.optimizer, budget=args.budget, steps=args.steps,
            seed=args.seed, workers=args.workers,
            executor=args.executor, address=args.address, callback=report, out=out, resume=args.resume,
            checkpoint_every=args.checkpoint_every, env_kwargs=env_kwargs or None, **hp)
    except (ValueError, OSError) as error:
        progress.close()
        return usage_error(str(error))
    except KeyboardInterrupt:
        progress.close()
        where = f"; it resumes from its last checkpoint with: bsr-gym train --resume --out {out}" if out else \
            " (no --out: nothing was saved)"
        print(f"bsr-gym: interrupted{where}", file=sys.stderr)
        return 130
    progress.close()
    unit = "episodes" if result.best_x is None else "evaluations"
    print(f"best fitness {result.best_fitness:.4f} after {len(result.history)} {unit} in "
          f"{time.perf_counter() - start:.1f} s ({result.retried} re-run after a worker died)")
    if out is not None:
        print(f"run folder: {out}/ ({', '.join(sorted(path.name for path in out.iterdir()))})")
        if not args.no_media:
            _media(out, result)
    else:
        print("nothing was saved (no --out): add --out DIR to keep the history, the best controller and a checkpoint")
    return 0


def _media(out: Path, result) -> None:
    """The learning curve and a GIF of the best motion, when the `viz` extra is installed."""
    try:
        from bsr_gym.optimizers import plots
        from bsr_gym.render import write_video
    except ImportError:
        return
    try:
        plots.evaluations(result.history, out / "learning_curve.png", title=f"{result.env_id}, {result.optimizer}")
        if result.best_x is None:  # a per-step agent: its controller is policy.zip
            print(f"learning curve: {out / 'learning_curve.png'}\npolicy: {out / 'policy.zip'}")
            return
        from bsr_gym import optimizers
        frames = frames_of(result.env_id, result.best_x, **optimizers.RunFolder(out).config.get("env_kwargs", {}))
        print(f"learning curve: {out / 'learning_curve.png'}\nbest motion: {write_video(frames, out / 'best.gif')}")
    except MissingEngine as error:
        print(f"(no GIF: {error})")
    except ImportError as error:
        print(f"(no plot or GIF: {error}; pip install 'bsr-gym[viz]')")


def _seed(args: argparse.Namespace) -> int:
    """A sensor-BSR seed imitating a time-based controller (bsr_gym.optimizers.seeding), for train --x0."""
    from bsr_gym.optimizers.seeding import seed_from_time

    env_kwargs = key_values(args.env_kwarg, "--env-kwarg")
    if env_kwargs.get("controller", "sensor") != "sensor":
        return usage_error("seed makes a sensor controller; leave out --env-kwarg controller=...")
    try:
        teacher = start_vector(args.teacher, args.env, {**env_kwargs, "controller": "time"})
        seed = seed_from_time(args.env, teacher, env_kwargs, args.max_evaluations,
                              progress=None if args.quiet else print)
    except ValueError as error:
        return usage_error(str(error))
    # an env whose default controller is time-based (Rex) is searched with controller=sensor
    flag = "" if gym.make(args.env).unwrapped.controller_kind == "sensor" else " --env-kwarg controller=sensor"
    out = Path(args.out)
    out.write_text(json.dumps({"env_id": args.env, "env_kwargs": env_kwargs, "from": args.teacher, **seed.as_dict()},
                              indent=1))
    print("\n".join(seed.describe()))
    print(f"seed fitness {seed.fitness:.4f} after {seed.evaluations} evaluations in {seed.seconds:.1f} s: {out}\n"
          f"search on from it: bsr-gym train {args.env}{flag} --optimizer sphc --x0 {out} --hp initial=100")
    return 0


