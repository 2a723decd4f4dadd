"""Evaluators: run a batch of controllers through an env, in order, on one core or many.

- :class:`SerialEvaluator`: in this process.
- :class:`ProcessEvaluator`: n spawned local processes, one env each, each given one
  contiguous share of the batch. A worker that dies mid-evaluation (killed, segfault) breaks
  the pool; the pool is rebuilt and the unfinished shares run again (``retried`` counts the
  evaluations re-run).
- :class:`~bsr_gym.optimizers.ray_evaluation.RayEvaluator` (its own module, as Ray is optional):
  long-lived Ray actors on a local or remote Ray cluster.

With scenarios (``scenarios=[...]`` of an articulated env), the parallel evaluators split a batch
into plays, one per candidate and scenario, so a batch of 20 candidates of 24 scenarios is 480
pieces of work for the cluster instead of 20; the plays are put back together exactly as the env
does (:func:`bsr_gym.envs.base.combine_plays`). An evaluation does not depend on which process
ran it or its plays, and results come back in batch order, so the number of workers and the
executor never change a run's outcome.
"""
from __future__ import annotations

import ast
import functools
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

import gymnasium as gym
import numpy as np

from bsr_gym.engines import EngineWarning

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


def run_share(env: gym.Env, vectors: np.ndarray, plays: list[tuple[int, int]] | None) -> list:
    """What a worker does with its share of a batch: every evaluation of ``vectors`` (``plays`` None),
    or the plays ``(candidate, scenario)`` of them, each a dict of
    :meth:`bsr_gym.envs.base.BSREnv.play_scenarios`."""
    if plays is None:
        return evaluate_batch(env, vectors)
    unwrapped = env.unwrapped
    valid = [unwrapped.validate(x) for x in vectors]
    return [unwrapped.play_scenarios(valid[i], [k])[0] for i, k in plays]


class BatchPlan:
    """How a batch is cut into ``parts`` contiguous shares, and put back together.

    Without scenarios a share is a run of candidates. With ``scenarios`` > 1 it is a run of plays
    (candidate i, scenario k), in the order i, k, so the shares fill many workers even when the
    batch is small; each candidate's plays are combined with ``aggregate`` as the env would."""

    def __init__(self, parts: int, scenarios: int = 0, aggregate: str | float = "mean") -> None:
        self.parts, self.scenarios, self.aggregate = parts, scenarios, aggregate

    def shares(self, batch: np.ndarray) -> list[tuple[int, np.ndarray, list[tuple[int, int]] | None]]:
        """``(first row, vectors, plays)`` of each share: the candidates from that row of the batch
        on, and the plays of them (candidate within the share, scenario), or None for all of them."""
        if self.scenarios <= 1:
            return [(int(c[0]), batch[c], None) for c in np.array_split(np.arange(len(batch)), self.parts) if c.size]
        plays = [(i, k) for i in range(len(batch)) for k in range(self.scenarios)]
        out = []
        for chunk in np.array_split(np.arange(len(plays)), self.parts):
            if chunk.size:
                mine = [plays[j] for j in chunk]
                first = mine[0][0]
                out.append((first, batch[first:mine[-1][0] + 1], [(i - first, k) for i, k in mine]))
        return out

    def assemble(self, results: list[list]) -> list[tuple[float, dict[str, Any]]]:
        flat = [r for share in results for r in share]
        if self.scenarios <= 1:
            return flat
        from bsr_gym.envs.base import combine_plays

        k = self.scenarios
        combined = [combine_plays(flat[i * k:(i + 1) * k], self.aggregate) for i in range(len(flat) // k)]
        return [(float(fitness), info) for fitness, info in combined]


def plan_for(env_id: str, env_kwargs: dict | None, parts: int) -> BatchPlan:
    """The :class:`BatchPlan` of an env: its scenario count and aggregate from its keywords."""
    kwargs = {**gym.spec(env_id).kwargs, **(env_kwargs or {})}
    return BatchPlan(parts, len(kwargs.get("scenarios") or ()), kwargs.get("aggregate", "mean"))


def _split(results: list) -> tuple[list[float], list[dict]]:
    return [r[0] for r in results], [r[1] for r in results]


def timed_share(env: gym.Env, vectors: np.ndarray, plays: list[tuple[int, int]] | None) -> tuple[list, float]:
    """:func:`run_share` in a worker, and the CPU seconds it took there (the parent counts its own)."""
    started = time.process_time()
    results = run_share(env, vectors, plays)
    return results, time.process_time() - started


class SerialEvaluator:
    """Evaluates in this process."""

    retried = 0
    worker_cpu = 0.0  # CPU seconds of evaluations in other processes: none here (this process's own count them)

    def __init__(self, env_id: str, env_kwargs: dict | None = None) -> None:
        self.env = make_env(env_id, env_kwargs)

    def __call__(self, batch: np.ndarray) -> tuple[list[float], list[dict]]:
        return _split(evaluate_batch(self.env, batch))

    def close(self) -> None:
        self.env.close()


_worker_env: gym.Env | None = None


def exit_with_parent(parent: int) -> None:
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
    exit_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle, once
    warnings.simplefilter("ignore", EngineWarning)  # the parent said which engine runs the figure, once
    _worker_env = make_env(env_id, env_kwargs)


def _run_in_worker(vectors: np.ndarray, plays: list[tuple[int, int]] | None) -> tuple[list, float]:
    return timed_share(_worker_env, vectors, plays)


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
    line, guards = frame.f_lineno, _main_guards(path)
    if guards is None:
        return None
    return None if any(first <= line <= last for first, last in guards) else f"{path}:{line}"


@functools.lru_cache(maxsize=None)
def _main_guards(path: str) -> tuple[tuple[int, int], ...] | None:
    """The line spans of the script's ``if __name__ == "__main__":`` blocks (None: unreadable),
    read once: the running code is the script as it was, so an edit during a long run (a later
    stage's search asking again) must not move the lines it is checked against."""
    try:
        tree = ast.parse(open(path).read())
    except (OSError, SyntaxError, ValueError):
        return None

    def is_main_test(test: ast.expr) -> bool:
        return (isinstance(test, ast.Compare) and len(test.comparators) == 1
                and {ast.unparse(test.left), ast.unparse(test.comparators[0])} == {"__name__", "'__main__'"})

    return tuple((node.lineno, node.end_lineno) for node in ast.walk(tree)
                 if isinstance(node, ast.If) and is_main_test(node.test))


class ProcessEvaluator:
    """Evaluates in ``workers`` spawned processes, one env each, replacing workers that die."""

    def __init__(self, env_id: str, workers: int, env_kwargs: dict | None = None) -> None:
        check_executor(workers, "process")
        self.env_id, self.workers, self.env_kwargs = env_id, workers, env_kwargs
        self.plan = plan_for(env_id, env_kwargs, workers)
        self.retried, self.worker_cpu = 0, 0.0  # worker_cpu: CPU seconds the workers spent evaluating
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
        # one contiguous share per worker: a message each way per worker and batch, not per evaluation
        shares = self.plan.shares(batch)
        results: list = [None] * len(shares)
        attempts = np.zeros(len(shares), int)
        pending = set(range(len(shares)))
        while pending:
            try:
                futures = [(k, self.pool.submit(_run_in_worker, *shares[k][1:])) for k in sorted(pending)]
                for k, future in futures:
                    results[k], cpu = future.result()
                    self.worker_cpu += cpu
                    pending.discard(k)
            except BrokenProcessPool:
                attempts[list(pending)] += 1
                if attempts.max() > MAX_RETRIES:
                    bad = int(np.argmax(attempts))
                    first, vectors, _ = shares[bad]
                    raise RuntimeError(f"{self.env_id}: the worker evaluating candidates "
                                       f"{list(range(first, first + len(vectors)))} of the batch died {MAX_RETRIES + 1} "
                                       "times (killed, crashed, or could not start: see its traceback above)") from None
                self.retried += sum(len(shares[k][1]) for k in pending)
                self.pool.shutdown(wait=False, cancel_futures=True)
                self.pool = self._new_pool()
        return _split(self.plan.assemble(results))

    def close(self) -> None:
        """Stop the workers now, whatever they are doing: nothing they hold is needed (results and
        checkpoints are the parent's), and waiting for a pool that a Ctrl-C interrupted mid-batch
        can hang for good."""
        processes = list((getattr(self.pool, "_processes", None) or {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(timeout=5.0)
            if process.is_alive():
                process.kill()


EXECUTORS = ("process", "ray")


def check_executor(workers: int | None, executor: str, address: str | None = None) -> int:
    """The number of workers (None: all cores), or a ValueError for a bad count or executor, or a
    Ray address nothing answers at: before anything is made, so a bad start leaves nothing."""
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
        import ray

        if not ray.is_initialized():
            from bsr_gym.optimizers.ray_evaluation import check_reachable

            check_reachable(address)
    elif workers > 1 and (where := unguarded_call()) is not None:
        raise ValueError(f"workers={workers} starts worker processes, and each imports your script again, which "
                         f"would start the search once more ({where}): put the call under "
                         "`if __name__ == \"__main__\":`, or pass workers=1")
    return workers


def make_evaluator(env_id: str, workers: int | None = None, env_kwargs: dict | None = None,
                   executor: str = "process", address: str | None = None):
    """Serial for one local worker, otherwise the named executor; ``workers`` None = all cores
    (on Ray: every CPU of the cluster)."""
    counted = check_executor(1 if workers is None and executor == "ray" else workers, executor, address)
    if executor == "ray":
        from bsr_gym.optimizers.ray_evaluation import RayEvaluator

        return RayEvaluator(env_id, None if workers is None else counted, env_kwargs, address)
    return SerialEvaluator(env_id, env_kwargs) if counted == 1 else ProcessEvaluator(env_id, counted, env_kwargs)
