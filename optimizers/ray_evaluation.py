"""The Ray evaluator: long-lived actors on a local or remote Ray cluster (``pip install bsr-gym[ray]``).

One actor per worker, one env each, built once from a spec sent once per actor; each batch is one
task per share (:class:`~bsr_gym.optimizers.evaluation.BatchPlan`, as the process pool cuts it).
Ray restarts an actor whose process or node died, and its share runs again, so results never
depend on which actor ran what. Ray is imported only when an evaluator is made.
"""
from __future__ import annotations

import os
import signal
import time

import numpy as np

from bsr_gym.optimizers.evaluation import MAX_RETRIES, _split, make_env, plan_for, timed_share


class EnvWorker:
    """A Ray actor's state: one env, built once from ``(env_id, env_kwargs)`` and kept for the run.

    The spec travels once per actor, with its creation, never with a task (Ray keeps it to
    restart the actor; a spec too large to travel inline goes through the object store, Ray's
    own rule). Tasks carry only their share of the batch."""

    def __init__(self, env_id: str, env_kwargs: dict | None) -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        self.env = make_env(env_id, env_kwargs)

    def run(self, vectors: np.ndarray, plays: list[tuple[int, int]] | None) -> tuple[list, float]:
        return timed_share(self.env, vectors, plays)

    def pid(self) -> int:
        return os.getpid()


def check_reachable(address: str | None, timeout: float = 5.0) -> None:
    """A ValueError, at once, for a Ray address nothing answers at (``ray.init`` would retry for
    minutes). ``None``, ``"local"`` and ``"auto"`` are Ray's to resolve."""
    if address in (None, "local", "auto"):
        return
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            return
    except ValueError:
        raise ValueError(f"Ray address {address!r} is not HOST:PORT or ray://HOST:PORT") from None
    except OSError as error:
        raise ValueError(f"nothing answers at the Ray address {address!r} ({error.strerror or error}); start the "
                         "cluster first (`ray start --head` on its head node, docs/cluster.md) or check the address") from None


class RayEvaluator:
    """Evaluates on ``workers`` Ray actors (``pip install bsr-gym[ray]``; ``address`` as for
    ``ray.init``; ``workers`` None: one per CPU of the cluster). Each batch is cut into
    ``shares_per_worker`` shares per actor, handed out as actors come free (more shares balance
    evaluations of uneven length, at about a millisecond each). An actor whose process or node dies
    is restarted by Ray (on another node if need be) and its share is run again; results never
    depend on which actor ran what. ``retried`` counts the evaluations run again."""

    LOST_ATTEMPTS = 8  # a share whose actor is lost this many times in a row: the cluster cannot run it

    def __init__(self, env_id: str, workers: int | None, env_kwargs: dict | None = None, address: str | None = None,
                 shares_per_worker: int = 1) -> None:
        try:
            import ray
        except ImportError:
            raise ValueError("executor='ray' needs Ray: pip install 'bsr-gym[ray]'") from None
        self.ray = ray
        if not ray.is_initialized():
            # no address: a new local instance, as documented, even where `ray start` left one running
            ray.init(address=address or "local", num_cpus=None if address else workers, include_dashboard=False,
                     log_to_driver=False, configure_logging=False)
        if workers is None:
            workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.env_id, self.env_kwargs, self.workers, self.retried = env_id, env_kwargs, workers, 0
        self.worker_cpu = 0.0  # CPU seconds the actors spent evaluating
        self.plan = plan_for(env_id, env_kwargs, workers * max(1, int(shares_per_worker)))
        actor = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=MAX_RETRIES,
                           scheduling_strategy="SPREAD")(EnvWorker)
        self.actors = [actor.remote(env_id, env_kwargs) for _ in range(workers)]

    def pids(self) -> list[int]:
        """Process ids of the actors (for tests that kill one)."""
        return self.ray.get([a.pid.remote() for a in self.actors])

    def __call__(self, batch: np.ndarray) -> tuple[list[float], list[dict]]:
        from ray.exceptions import RayActorError

        shares = self.plan.shares(batch)
        results: list = [None] * len(shares)
        attempts = np.zeros(len(shares), int)
        todo, free, running = list(range(len(shares)))[::-1], list(self.actors), {}
        while todo or running:
            while todo and free:
                k, actor = todo.pop(), free.pop(0)
                running[actor.run.remote(*shares[k][1:])] = (k, actor)
            (done,), _ = self.ray.wait(list(running), num_returns=1)
            k, actor = running.pop(done)
            free.append(actor)
            try:
                results[k], cpu = self.ray.get(done)
                self.worker_cpu += cpu
            except RayActorError:  # its process or node died; Ray restarts the actor, we run the share again
                attempts[k] += 1
                if attempts[k] >= self.LOST_ATTEMPTS:
                    first, vectors, _ = shares[k]
                    raise RuntimeError(f"{self.env_id}: the Ray actor evaluating candidates "
                                       f"{list(range(first, first + len(vectors)))} of the batch was lost "
                                       f"{self.LOST_ATTEMPTS} times (its process or node died, and Ray could not "
                                       "restart it: is there a free CPU left in the cluster?)") from None
                self.retried += len(shares[k][1])
                todo.append(k)
                time.sleep(min(0.25 * 2 ** attempts[k], 8.0))  # give Ray time to restart it
        return _split(self.plan.assemble(results))

    def close(self) -> None:
        for a in self.actors:  # the actors, not the Ray runtime: that belongs to the caller (or ray.init's process)
            self.ray.kill(a)
