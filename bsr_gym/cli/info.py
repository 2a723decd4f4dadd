"""bsr-gym list and bench: what is here and how fast it runs."""
from __future__ import annotations

import argparse

import numpy as np

import gymnasium as gym

from bsr_gym.engines import MissingEngine


def _list(args: argparse.Namespace) -> int:
    import bsr_gym

    print(f"{'env id':26s} {'character':16s} {'task':11s} {'controllers':12s} parameters")
    for env_id in bsr_gym.ENV_SPECS:
        try:
            env = gym.make(env_id).unwrapped
        except MissingEngine:  # a URDF robot without PyBullet
            print(f"{env_id:26s} (needs PyBullet, not installed)")
            continue
        counts = {}
        if hasattr(env, "controller_kinds"):  # each kind's genome from the env's own registry of them, no world built
            from bsr_gym.controllers.kinds import CONTROLLERS

            made = gym.spec(env_id).kwargs
            for kind in env.controller_kinds:
                try:
                    counts[kind] = CONTROLLERS[kind](env.character, made.get("n_rules"), made.get("t_per"),
                                                     env.physics.time_step).size
                except ValueError:  # a controller this figure cannot have (a URDF robot has no mirror)
                    pass
        counts = counts or {"time": env.genome.size}
        character = getattr(env, "character", None)
        name = character.name if character is not None else env.spec_data.name
        print(f"{env_id:26s} {name:16s} {env.task.name:11s} {','.join(counts):12s} "
              f"{' '.join(f'{k}={n}' for k, n in counts.items())}")
        env.close()
    print(f"\n{'per-step twin':33s} {'observation':>11s} {'action':>6s} {'control rate':>12s}")
    for env_id in bsr_gym.CONTROL_SPECS:
        try:
            env = gym.make(env_id).unwrapped
        except MissingEngine:
            print(f"{env_id:33s} (needs PyBullet, not installed)")
            continue
        print(f"{env_id:33s} {env.observation_space.shape[0]:11d} {env.action_space.shape[0]:6d} {env.control_rate:9.0f} Hz")
        env.close()
    print("each twin also at -v1: its commands follow the actions through a 50 ms lag (command_tau=0.05) by default")
    _characters()
    _shipped()
    _registries()
    return 0


def _registries() -> None:
    """The other registries, one line each: what an env's keywords and --optimizer may name."""
    from bsr_gym import optimizers
    from bsr_gym.envs import articulated, mr_jello, policy_search
    from bsr_gym.tasks import TASKS

    print()
    print("tasks: " + ", ".join(f"{name} ({entry.figure.replace('_', '-')})" for name, entry in TASKS.items())
          + "; any env takes task=NAME of its figure's kind")
    print("controllers (rods, robots): " + ", ".join(articulated.CONTROLLERS) + "; controller=NAME")
    print(f"engines: rods and robots {', '.join(articulated.ENGINES)}; lattices {', '.join(mr_jello.ENGINES)}; backend=NAME")
    print("policies (BSR/<Env>Policy-v0, -v1: a neural policy's weights per step): " + ", ".join(policy_search.POLICIES))
    print("optimizers: " + ", ".join(optimizers.available()) + f"; plug-ins add theirs through the entry-point group "
          f"{optimizers.ENTRY_POINT_GROUP!r} (docs/optimizers.md)")
    from bsr_gym.suites import shipped

    print("benchmark suites: " + ", ".join(shipped()) + "; bsr-gym bench-opt --suite NAME (docs/benchmark.md)")


def _characters() -> None:
    from bsr_gym.characters import KINDS, character_names, load_character

    print(f"\n{'character file':16s} {'kind':12s} {'name':18s} size")
    for name in character_names():
        try:
            spec = load_character(name)
        except MissingEngine:
            print(f"{name:16s} (a URDF robot: needs PyBullet, not installed)")
            continue
        kind = next(k for k, cls in KINDS.items() if isinstance(spec, cls))
        size = (f"{len(spec.nodes)} masses, {spec.n_springs} springs" if hasattr(spec, "springs")
                else f"{spec.n_angles} joint angles, {len(spec.foot_indices)} feet")
        print(f"{name:16s} {kind:12s} {spec.name:18s} {size}")
    print("any env takes one: --env-kwarg character=NAME or character=PATH.json (docs/characters.md)")


def _shipped() -> None:
    from bsr_gym import pretrained

    shipped_all = [pretrained.load(name) for name in pretrained.names()]
    width = max(len(s.name) for s in shipped_all) + 1
    ids = max(len(s.env_id) for s in shipped_all) + 1
    print(f"\n{'shipped controller':{width}s} {'env id':{ids}s} {'controller':11s} {'fitness':>8s}  found by")
    cannot = {}
    for shipped in shipped_all:
        kind = shipped.env_kwargs.get("controller") or gym.spec(shipped.env_id).kwargs.get("controller", "time")
        if gym.spec(shipped.env_id).entry_point.startswith("bsr_gym.envs.mr_jello"):
            kind = "mass-spring"
        how = shipped.provenance
        reason = shipped.unplayable()
        if reason is not None:
            cannot[shipped.name] = reason
        print(f"{shipped.name:{width}s} {shipped.env_id:{ids}s} {kind:11s} {shipped.fitness:8.3f}  {how['optimizer']}, "
              f"{how['evaluations']:,} evaluations" + ("  (*)" if reason else ""))
    if cannot:
        print("(*) not as recorded on this installation: " + "; ".join(f"{n}: {r}" for n, r in cannot.items()))
    print("sequences: " + ", ".join(f"{k} ({' + '.join(v)})" for k, v in pretrained.SEQUENCES.items())
          + "; play one with: bsr-gym replay NAME --pretrained")


def _bench(args: argparse.Namespace) -> int:
    import bsr_gym
    from bsr_gym.benchmark import bench_envs
    from bsr_gym.cli.common import key_values, usage_error

    env_kwargs = key_values(args.env_kwarg, "--env-kwarg")
    env_ids = args.env or list(bsr_gym.ENV_SPECS)
    try:
        for env_id in env_ids:  # refuse bad keywords before any timing starts
            gym.make(env_id, **env_kwargs).close()
    except (ValueError, TypeError) as error:
        return usage_error(str(error))
    print(f"{'env':26s} {'ms/eval':>8s} {'ms in step':>10s} {'outside step':>13s}   (random controllers)")
    for env_id, ms, step_ms, outside in bench_envs(env_ids, args.evaluations, env_kwargs=env_kwargs):
        if np.isnan(step_ms):  # an engine without PyBullet: no stepSimulation to split off
            print(f"{env_id:26s} {ms:8.3f} {'-':>10s} {'-':>12s}")
        else:
            print(f"{env_id:26s} {ms:8.1f} {step_ms:10.1f} {outside:12.0%}")
    return 0


