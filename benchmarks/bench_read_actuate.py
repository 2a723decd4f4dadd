"""The per-step Python of PyBullet's rod figures: reading the joints and setting the PD torques,
the old forms against the ones in bsr_gym/sim/articulated.py, interleaved in one run.

    python benchmarks/bench_read_actuate.py [--calls 20000] [--rounds 5]

Every physics step of a rod figure on PyBullet reads its joints (getJointStates, then the angles
and rates as arrays) and sets the torques (the PD law, clipped). Both forms give the same numbers
bit for bit (tests/test_pretrained.py replays every shipped controller to its recorded fitness).
"""
from __future__ import annotations

import timeit

import gymnasium as gym
import numpy as np

import bsr_gym  # noqa: F401
from bsr_gym.engines import pybullet as p
from bsr_gym.cli.common import OneLineParser


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000, help="calls per timing")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (the best of each is printed)")
    args = parser.parse_args()
    if args.calls < 1 or args.rounds < 1:
        parser.error("--calls and --rounds must be at least 1")
    env = gym.make("BSR/RexWalk-v0").unwrapped
    body, client = env.body, env.body.world.client
    joints, n = body.joints, len(body.joints)
    kp, kd, limit = body.kp, body.kd, body.max_torque
    target, q, qd = np.full(n, 0.1), np.zeros(n), np.full(n, 0.2)

    def read_old():
        return np.array([s[:2] for s in p.getJointStates(body.id, joints, physicsClientId=client)]).T

    def read_new():
        angles, rates = list(zip(*p.getJointStates(body.id, joints, physicsClientId=client)))[:2]
        return np.array(angles), np.array(rates)

    def pd_old():
        return np.clip(kp * (target - q) - kd * qd, -limit, limit)

    def pd_new():
        torque = kp * (target - q)
        torque -= kd * qd
        return np.minimum(np.maximum(torque, -limit, out=torque), limit, out=torque)

    assert all((a == b).all() for a, b in zip(read_old(), read_new())) and (pd_old() == pd_new()).all()
    rounds = {name: [] for name in ("read_old", "read_new", "pd_old", "pd_new", "getJointStates")}
    calls = {"read_old": read_old, "read_new": read_new, "pd_old": pd_old, "pd_new": pd_new,
             "getJointStates": lambda: p.getJointStates(body.id, joints, physicsClientId=client)}
    for _ in range(args.rounds):  # interleaved rounds; the best of each
        for name, call in calls.items():
            rounds[name].append(timeit.timeit(call, number=args.calls) / args.calls * 1e6)
    best = {name: min(times) for name, times in rounds.items()}
    print(f"getJointStates itself: {best['getJointStates']:.2f} us")
    print(f"read:  {best['read_old']:.2f} -> {best['read_new']:.2f} us ({best['read_old'] / best['read_new']:.2f}x)")
    print(f"PD:    {best['pd_old']:.2f} -> {best['pd_new']:.2f} us ({best['pd_old'] / best['pd_new']:.2f}x)")
    print(f"saved per physics step: {best['read_old'] + best['pd_old'] - best['read_new'] - best['pd_new']:.2f} us")
    env.close()


if __name__ == "__main__":
    main()
