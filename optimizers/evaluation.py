"""Evaluators: run a batch of controllers through an env, in order, on one core or many.

- :class:`SerialEvaluator`: in this process.
- :class:`ProcessEvaluator`: n spawned local processes, one env each, each given one
  contiguous share of the batch. A worker that dies mid-evaluation (killed, segfault) breaks
  the pool; the pool is rebuilt and the unfinished shares run again (``retried`` counts the
  evaluations re-run).
- :class:`RayEvaluator`: Ray tasks on a local or remote Ray cluster (``address``), each worker
  process caching its env; Ray itself re-runs tasks whose worker died.

An evaluation does not depend on which process ran it, and results come back in batch order,
so the number of workers and the executor never change a run's outcome.
"""
from __future__ import annotations

import ast
import multiprocessing as mp
import os
import sys
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

import gymnasium as gym
import numpy as np

MAX_RETRIES = 3  # per evaluation; one that kills its worker every time is a bug to report


def make_env(env_id: str, env_kwargs: dict | None = None) -> gym.Env:
    import bsr_gym  # noqa: F401  (registers the ids in a fresh worker process)

    env = gym.make(env_id, **(env_kwargs or {}))
    env.reset(seed=0)
    return env


def evaluate(env: gym.Env, x: np.ndarray) -> tuple[float, dict[str, Any]]:
    """One evaluation through the public step API (validation included)."""
    _, fitness, _, _, info = env.step(x)
    return float(fitness), info


def evaluate_batch(env: gym.Env, batch: np.ndarray) -> list[tuple[float, dict[str, Any]]]:
    """Every evaluation of ``batch``: one ``step_batch`` call where the env has one (a batched
    engine simulates them together; each result is the one ``step`` gives), else ``step`` each."""
    step_batch = getattr(env.unwrapped, "step_batch", None)
    if step_batch is None or len(batch) == 0:
        return [evaluate(env, x) for x in batch]
    fitnesses, infos = step_batch(batch)
    return [(float(f), info) for f, info in zip(fitnesses, infos)]


def _split(results: list) -> tuple[list[float], list[dict]]:
    return [r[0] for r in results], [r[1] for r in results]


class SerialEvaluator:
    """Evaluates in this process."""

    retried = 0

    def __init__(self, env_id: str, env_kwargs: dict | None = None) -> None:
        self.env = make_env(env_id, env_kwargs)

    def __call__(self, batch: np.ndarray) -> tuple[list[float], list[dict]]:
        return _split(evaluate_batch(self.env, batch))

    def close(self) -> None:
        self.env.close()


_worker_env: gym.Env | None = None


def _exit_with_parent(parent: int) -> None:
    """End this worker when the process that started it is gone (killed with SIGKILL, it cannot
    say so): on Linux the kernel signals at once; elsewhere a thread looks every second."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before prctl took hold
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="bsr-gym-parent-watch").start()


def _init_worker(env_id: str, env_kwargs: dict | None, parent: int) -> None:
    global _worker_env
    _exit_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle, once
    _worker_env = make_env(env_id, env_kwargs)


def _evaluate_in_worker(chunk: np.ndarray) -> list[tuple[float, dict[str, Any]]]:
    return evaluate_batch(_worker_env, chunk)


def unguarded_call() -> str | None:
    """``file:line`` where the main script's top-level code leads here outside an
    ``if __name__ == "__main__":`` block, or None. A spawned worker imports the main script again
    (Python skips that only for ``__main__.py`` files and ``python -c``), so such a call would run
    once more in every worker, and every worker would die starting its own."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if path is None or os.path.basename(path) == "__main__.py" or not os.path.isfile(path):
        return None
    frame = sys._getframe()
    while frame is not None and not (frame.f_globals is vars(main) and frame.f_code.co_name == "<module>"):
        frame = frame.f_back
    if frame is None:
        return None
    line = frame.f_lineno
    try:
        tree = ast.parse(open(path).read())
    except (OSError, SyntaxError, ValueError):
        return None

    def is_main_test(test: ast.expr) -> bool:
        return (isinstance(test, ast.Compare) and len(test.comparators) == 1
                and {ast.unparse(test.left), ast.unparse(test.comparators[0])} == {"__name__", "'__main__'"})

    guarded = any(isinstance(node, ast.If) and is_main_test(node.test) and node.lineno <= line <= node.end_lineno
                  for node in ast.walk(tree))
    return None if guarded else f"{path}:{line}"


class ProcessEvaluator:
    """Evaluates in ``workers`` spawned processes, one env each, replacing workers that die."""

    def __init__(self, env_id: str, workers: int, env_kwargs: dict | None = None) -> None:
        check_executor(workers, "process")
        self.env_id, self.workers, self.env_kwargs = env_id, workers, env_kwargs
        self.retried = 0
        self.pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        # one BLAS thread per worker: the workers already fill the cores, and BLAS threads of
        # several processes fighting over them cost 10 % of the throughput here
        for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(variable, "1")
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn"),
                                   initializer=_init_worker, initargs=(self.env_id, self.env_kwargs, os.getpid()))

    def pids(self) -> list[int]:
        """Process ids of the live workers (for monitoring, and for tests that kill one)."""
        return list(getattr(self.pool, "_processes", None) or {})

    def __call__(self, batch: np.ndarray) -> tuple[list[float], list[dict]]:
        # one contiguous chunk per worker: a message each way per worker and batch, not per evaluation
        chunks = [c for c in np.array_split(np.arange(len(batch)), self.workers) if c.size]
        results: list = [None] * len(batch)
        attempts = np.zeros(len(chunks), int)
        pending = set(range(len(chunks)))
        while pending:
            try:
                futures = [(k, self.pool.submit(_evaluate_in_worker, batch[chunks[k]])) for k in sorted(pending)]
                for k, future in futures:
                    for i, result in zip(chunks[k], future.result()):
                        results[i] = result
                    pending.discard(k)
            except BrokenProcessPool:
                attempts[list(pending)] += 1
                if attempts.max() > MAX_RETRIES:
                    bad = chunks[int(np.argmax(attempts))]
                    raise RuntimeError(f"{self.env_id}: the worker evaluating candidates {bad.tolist()} of the batch "
                                       f"died {MAX_RETRIES + 1} times (killed, crashed, or could not start: "
                                       f"see its traceback above)") from None
                self.retried += sum(len(chunks[k]) for k in pending)
                self.pool.shutdown(wait=False, cancel_futures=True)
                self.pool = self._new_pool()
        return _split(results)

    def close(self) -> None:
        self.pool.shutdown(cancel_futures=True)


def _ray_evaluate(env_id: str, env_kwargs: dict | None, x: np.ndarray) -> tuple[float, dict[str, Any]]:
    global _worker_env
    key = (env_id, repr(env_kwargs))
    if _worker_env is None or getattr(_worker_env, "_bsr_key", None) != key:
        _worker_env = make_env(env_id, env_kwargs)
        _worker_env._bsr_key = key
    return evaluate(_worker_env, x)


class RayEvaluator:
    """Evaluates as Ray tasks (``pip install bsr-gym[ray]``); ``address`` as for ``ray.init``."""

    retried = 0  # Ray re-runs tasks of dead workers itself (max_retries) and does not report it

    def __init__(self, env_id: str, workers: int, env_kwargs: dict | None = None, address: str | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise ValueError("executor='ray' needs Ray: pip install 'bsr-gym[ray]'") from None
        self.ray = ray
        if not ray.is_initialized():
            ray.init(address=address, num_cpus=None if address else workers, include_dashboard=False,
                     log_to_driver=False, configure_logging=False)
        self.env_id, self.env_kwargs = env_id, env_kwargs
        self._task = ray.remote(max_retries=MAX_RETRIES)(_ray_evaluate)

    def __call__(self, batch: np.ndarray) -> tuple[list[float], list[dict]]:
        refs = [self._task.remote(self.env_id, self.env_kwargs, x) for x in batch]
        return _split(self.ray.get(refs))

    def close(self) -> None:
        pass  # the Ray runtime belongs to the caller (or to ray.init's process)


EXECUTORS = ("process", "ray")


def check_executor(workers: int | None, executor: str) -> int:
    """The number of workers (None: all cores), or a ValueError for a bad count or executor."""
    if isinstance(workers, bool) or not (workers is None or isinstance(workers, (int, np.integer))):
        raise ValueError(f"workers must be a positive integer or None (all cores), got {workers!r}")
    workers = os.cpu_count() or 1 if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; valid: {', '.join(EXECUTORS)}")
    if executor == "ray":
        from importlib.util import find_spec

        if find_spec("ray") is None:
            raise ValueError("executor='ray' needs Ray: pip install 'bsr-gym[ray]'")
    elif workers > 1 and (where := unguarded_call()) is not None:
        raise ValueError(f"workers={workers} starts worker processes, and each imports your script again, which "
                         f"would start the search once more ({where}): put the call under "
                         "`if __name__ == \"__main__\":`, or pass workers=1")
    return workers


def make_evaluator(env_id: str, workers: int | None = None, env_kwargs: dict | None = None,
                   executor: str = "process", address: str | None = None):
    """Serial for one local worker, otherwise the named executor; ``workers`` None = all cores."""
    workers = check_executor(workers, executor)
    if executor == "ray":
        return RayEvaluator(env_id, workers, env_kwargs, address)
    return SerialEvaluator(env_id, env_kwargs) if workers == 1 else ProcessEvaluator(env_id, workers, env_kwargs)
