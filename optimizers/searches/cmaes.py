"""CMA-ES through pycma."""
from __future__ import annotations

import functools
import warnings

import numpy as np

from bsr_gym.optimizers.base import Optimizer, register


def _cma():
    """pycma, imported when a CMA-ES is made (it imports matplotlib and scipy.stats: a second that
    ``bsr-gym --help`` and ``list`` need not wait for)."""
    with warnings.catch_warnings():  # without the viz extra pycma warns on import that it cannot plot; we never ask it to
        warnings.filterwarnings("ignore", message="Could not import matplotlib", category=UserWarning)
        import cma
    return cma


@functools.cache
def _blas():
    """The loaded BLAS libraries (threadpoolctl reads them once: 6 ms; a limit then costs 8 us)."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def one_blas_thread():
    """BLAS on one thread while pycma samples and updates, then as it was. OpenBLAS splits its
    larger products (pycma's eigendecomposition) over threads, one per core by default, and the
    split changes the order of the sums: on two threads the quick suite's Mr. Jello and worm runs
    moved by up to 1.2e-7 from one thread's. On one thread a seed gives one run whatever the cores
    (tests/test_optimizers.py)."""
    return _blas().limit(limits=1, user_api="blas")


@register
class CMAES(Optimizer):
    """pycma's CMA-ES on the box [-1, 1]^D, started at the centre or at ``x0``.

    Pitfalls handled: pycma minimizes (it is told -fitness); its seed 0 or None means "seed from
    the clock", so our seed s becomes pycma seed s + 1 (always fixed, never the clock); by default
    it samples from numpy's global RNG, so it is given its own generator instead (other users of
    np.random cannot change the run, and a resume that replays the run asks the same candidates);
    the box is enforced by pycma's bound handling and candidates are clipped to it.

    ``batch_size`` is the population size lambda, so the driver asks one generation at a time.
    Asking other sizes works too: candidates are served from the current generation in order (at
    most what is left of it), and it is told to pycma once its lambda results are in; only then is
    the next one sampled. pycma's step-size rule for D >= 300 (TPA) fails on a second ``ask``
    before the ``tell``, and every rule assumes a generation is sampled from the updated mean.

    Hyperparameters: ``sigma0`` (0.3), ``popsize`` (pycma's default 4 + 3 ln D), ``options``
    (a dict passed to pycma as is), ``x0`` (the first mean, a warm start; default the centre).
    """

    name = "cmaes"
    # pycma's state is a library's object, not data: a resume asks and tells the run's history again
    resumes_by_replay = True

    def __init__(self, problem, seed=0, budget=None, sigma0: float = 0.3, popsize: int | None = None,
                 options: dict | None = None, x0=None) -> None:
        super().__init__(problem, seed, budget, x0)
        self._random = np.random.RandomState(self.seed + 1)  # pycma's own, so a replay asks what the run asked
        opts = {"seed": self.seed + 1, "bounds": [-1.0, 1.0], "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "randn": self._random.randn}
        if popsize is not None:
            opts["popsize"] = int(popsize)
        opts.update(options or {})
        saved = np.random.get_state()
        cma = _cma()
        with one_blas_thread():
            self.es = cma.CMAEvolutionStrategy(np.zeros(self.dim) if self.x0 is None else self.x0, float(sigma0), opts)
        np.random.set_state(saved)  # pycma seeds numpy's global RNG; leave the caller's alone
        self.batch_size = int(self.es.popsize)
        self._queue: list[np.ndarray] = []
        self._told_x: list[np.ndarray] = []
        self._told_f: list[float] = []

    _untold = 0  # candidates served and not yet told (a class default: checkpoints from before it resume)

    def ask(self, n: int) -> np.ndarray:
        if not self._queue:
            if self._untold:
                raise RuntimeError(f"cmaes: all {self.batch_size} candidates of this generation were asked for and "
                                   f"{self._untold} are not told yet; tell their fitness before asking again")
            with one_blas_thread():
                self._queue = [np.clip(np.asarray(c, float), -1.0, 1.0) for c in self.es.ask()]
        batch, self._queue = self._queue[:max(n, 1)], self._queue[max(n, 1):]
        self._untold += len(batch)
        return np.array(batch)

    def update(self, x: np.ndarray, fitness: np.ndarray, infos: list[dict]) -> None:
        self._untold -= len(x)
        self._told_x.extend(x)
        self._told_f.extend(-fitness)  # pycma minimizes
        while len(self._told_f) >= self.batch_size:
            k = self.batch_size
            with one_blas_thread():
                self.es.tell(self._told_x[:k], self._told_f[:k])
            self._told_x, self._told_f = self._told_x[k:], self._told_f[k:]
