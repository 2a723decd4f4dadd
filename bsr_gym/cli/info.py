"""bsr-gym list and bench: what is here and how fast it runs."""
from __future__ import annotations

import argparse

import gymnasium as gym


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
    _shipped()
    return 0


def _shipped() -> None:
    from bsr_gym import pretrained

    print(f"\n{'shipped controller':20s} {'env id':22s} {'controller':10s} {'fitness':>8s}  found by")
    for name in pretrained.names():
        shipped = pretrained.load(name)
        kind = shipped.env_kwargs.get("controller") or gym.spec(shipped.env_id).kwargs.get("controller", "time")
        if "character" not in gym.spec(shipped.env_id).kwargs:
            kind = "mass-spring"
        how = shipped.provenance
        print(f"{name:20s} {shipped.env_id:22s} {kind:10s} {shipped.fitness:8.3f}  {how['optimizer']}, "
              f"{how['evaluations']:,} evaluations")
    print("sequences: " + ", ".join(f"{k} ({' + '.join(v)})" for k, v in pretrained.SEQUENCES.items())
          + "; play one with: bsr-gym replay NAME --pretrained")


def _bench(args: argparse.Namespace) -> int:
    import bsr_gym
    from bsr_gym.benchmark import bench_envs

    print(f"{'env':26s} {'ms/eval':>8s} {'ms in step':>10s} {'outside step':>13s}   (random controllers)")
    for env_id, ms, step_ms, outside in bench_envs(args.env or list(bsr_gym.ENV_SPECS), args.evaluations):
        print(f"{env_id:26s} {ms:8.1f} {step_ms:10.1f} {outside:12.0%}")
    return 0


