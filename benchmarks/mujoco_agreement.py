"""Do PyBullet and MuJoCo rank controllers alike? Per task, the fitness of the same controllers on
both engines: Spearman's rank correlation over random and searched controllers, and whether the
shipped controllers (found on PyBullet) pass their bars on MuJoCo.

    python benchmarks/mujoco_agreement.py                  # 8 tasks x 200 controllers, ten minutes or so
    python benchmarks/mujoco_agreement.py --random 20 --searched 20 --only rex-walk

The searched controllers are the candidates of a CMA-ES run on PyBullet (``--search``
evaluations, seed 0), taken evenly along the run, so they span the fitness range from random to
good: from the centre, or for the sensor controller from the shipped one with sigma0 0.003 (at
the centre and at random points no rule's stimulus holds, and already at 0.01 around the shipped
walker almost every Bob falls at once: each scores the same 0.125); the random ones are uniform
in [-1, 1]^D. Same numbers on every run (seeded).
"""
from __future__ import annotations


import numpy as np
from scipy.stats import spearmanr

import bsr_gym  # noqa: F401
from bsr_gym import optimizers, pretrained
from bsr_gym.metrics import motion_report
from bsr_gym.cli.common import OneLineParser

TASKS = ("rex-walk", "rex-turn", "cujo-bound", "bob-biped", "bob-biped-time", "a1-walk", "laikago-walk", "mini-cheetah-walk")


def searched(shipped, budget: int, count: int) -> np.ndarray:
    """``count`` candidates taken evenly from a CMA-ES run on PyBullet."""
    env = shipped.make().unwrapped
    start = {"x0": shipped.x, "sigma0": 0.003} if env.controller_kind == "sensor" else {}
    opt = optimizers.make("cmaes", env.genome, seed=0, **start)
    seen = []
    while len(seen) < budget:
        x = opt.ask(opt.batch_size)
        opt.tell(x, [env.evaluate(v)[0] for v in x])
        seen.extend(x)
    env.close()
    return np.array(seen)[np.linspace(0, len(seen) - 1, count).round().astype(int)]


def fitnesses(name: str, backend: str, controllers: np.ndarray) -> np.ndarray:
    env = pretrained.load(name).make(backend=backend).unwrapped
    values = np.array([env.evaluate(x)[0] for x in controllers])
    env.close()
    return values


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=100)
    parser.add_argument("--searched", type=int, default=100)
    parser.add_argument("--search", type=int, default=600, help="evaluations of the CMA-ES run the searched ones come from")
    parser.add_argument("--only", nargs="*", choices=TASKS, default=list(TASKS))
    args = parser.parse_args()
    print(f"{'task':15} {'n':>4} {'rho all':>8} {'rho random':>10} {'rho searched':>12}   shipped on PyBullet -> MuJoCo")
    for name in args.only:
        shipped = pretrained.load(name)
        rng = np.random.default_rng(0)
        dim = shipped.x.size
        random = rng.uniform(-1, 1, (args.random, dim))
        found = searched(shipped, args.search, args.searched)
        both = np.vstack([random, found])
        bullet, mujoco = fitnesses(name, "pybullet", both), fitnesses(name, "mujoco", both)
        rho = [spearmanr(bullet[s], mujoco[s]).statistic for s in (slice(None), slice(0, len(random)), slice(len(random), None))]
        on_mujoco = motion_report(shipped.env_id, shipped.x, {**shipped.env_kwargs, "backend": "mujoco"}, shipped.bars)
        print(f"{name:15} {len(both):4d} {rho[0]:8.2f} {rho[1]:10.2f} {rho[2]:12.2f}   fitness {shipped.fitness:.3f} -> "
              f"{on_mujoco.fitness:.3f}, bars {'passed' if on_mujoco.passed else 'failed'} on MuJoCo")


if __name__ == "__main__":
    main()
