"""A scaling model of searches on Ray, from measurements here, checked on a simulated cluster.

    python benchmarks/cluster_scaling.py [--env BSR/MrJelloJump-v0] [--batch 20] [--nodes 1 2 4]

Measured on this machine (one run, warm workers):
- t, s: an evaluation's mean time and spread, over the random controllers of the measured batches
  (Rex's vary: the falls end early), one after another in this process;
- o_batch: the driver's own work per batch (CMA-ES's ask and tell of a generation of ``--batch``);
- o_share: what a share costs beyond its evaluations on a Ray actor (the task's round trip and
  the results' transfer), from batches of one candidate on one actor.
The model of a synchronous batch of B evaluations on N workers, each given one share of B/N:

    T(N, B) = o_batch + o_share + (B / N) t + s sqrt(B / N) sqrt(2 ln N)

(the last term: the barrier waits for the slowest of N shares; a share of m evaluations spreads
by s sqrt(m), and the largest of N is about sqrt(2 ln N) spreads above the mean), so a search
makes B / T(N, B) evaluations per second. It is checked against a local Ray cluster of
``--nodes`` simulated nodes of one CPU each (separate raylets on this machine; beyond its cores
the model is capped at them), then used to predict 8, 64 and 512 cores at the search's batch
and at a batch as large as the cluster (the population a user would set there).
"""
from __future__ import annotations

import os
import time

import gymnasium as gym
import numpy as np

import bsr_gym  # noqa: F401
from bsr_gym import optimizers
from bsr_gym.optimizers.evaluation import SerialEvaluator, evaluate
from bsr_gym.optimizers.ray_evaluation import RayEvaluator
from bsr_gym.cli.common import OneLineParser


def system_cpu_seconds() -> float:
    """CPU seconds used so far by Ray's own processes on this machine (raylets, GCS, agents), not its workers."""
    total = 0.0
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as handle:
                command = handle.read()
            if any(name in command for name in (b"raylet", b"gcs_server", b"dashboard", b"log_monitor", b"agent")):
                with open(f"/proc/{pid}/stat") as handle:
                    fields = handle.read().rsplit(")", 1)[1].split()
                total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except OSError:
            continue
    return total


def predict(n: int, batch: int, t: float, s: float, o_batch: float, o_share: float, cores: int | None = None) -> float:
    """Evaluations per second of batches of ``batch`` on ``n`` workers (``cores`` physical at most)."""
    workers = min(n, batch)
    slowdown = n / cores if cores and n > cores else 1.0  # oversubscribed: each worker runs at cores/n speed
    per_share = batch / workers
    barrier = s * np.sqrt(per_share) * np.sqrt(2 * np.log(workers)) if workers > 1 else 0.0
    return batch / (o_batch + o_share + slowdown * (per_share * t + barrier))


def measure_batches(evaluator, batches: np.ndarray) -> float:
    evaluator(batches[0])  # warm
    start = time.perf_counter()
    for b in batches:
        evaluator(b)
    return batches.shape[0] * batches.shape[1] / (time.perf_counter() - start)


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="BSR/MrJelloJump-v0")
    parser.add_argument("--batch", type=int, default=20, help="candidates per batch (CMA-ES: 20 for Mr. Jello, 17 for Rex)")
    parser.add_argument("--batches", type=int, default=12, help="batches per measured rate")
    parser.add_argument("--nodes", type=int, nargs="+", default=[1, 2, 4])
    args = parser.parse_args()
    import ray
    from ray.cluster_utils import Cluster

    env = gym.make(args.env).unwrapped
    rng = np.random.default_rng(0)
    batches = rng.uniform(-1, 1, (args.batches, args.batch, env.genome.size))
    times, public = [], gym.make(args.env)
    public.reset(seed=0)
    for x in batches.reshape(-1, env.genome.size):  # the very controllers the rates are measured on
        start = time.perf_counter()
        evaluate(public, x)  # the public step API, as a worker evaluates
        times.append(time.perf_counter() - start)
    t, s = float(np.mean(times)), float(np.std(times))
    opt = optimizers.make("cmaes", env.genome, popsize=args.batch)
    start, rounds = time.perf_counter(), 20
    for _ in range(rounds):
        x = opt.ask(args.batch)
        opt.tell(x, rng.normal(size=args.batch))
    o_batch = (time.perf_counter() - start) / rounds
    serial = measure_batches(SerialEvaluator(args.env), batches)

    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    local = {}
    for n in (1, 2):
        evaluator = RayEvaluator(args.env, n)
        local[n] = measure_batches(evaluator, batches)
        evaluator.close()
        time.sleep(0.5)
    one = RayEvaluator(args.env, 1)
    one(batches[0][:1])
    single = batches[:, :1]
    start = time.perf_counter()
    for b in single:
        one(b)
    o_share = max((time.perf_counter() - start) / len(single) - t, 0.0)
    one.close()
    ray.shutdown()
    cores = os.cpu_count() or 1
    print(f"{args.env}: evaluation t = {t * 1e3:.1f} ms (spread s = {s * 1e3:.1f} ms), driver per batch "
          f"o_batch = {o_batch * 1e3:.2f} ms, per share on Ray o_share = {o_share * 1e3:.2f} ms; "
          f"serial {serial:.1f} eval/s; this machine has {cores} cores")
    print(f"one local Ray node: 1 actor {local[1]:.1f} eval/s, 2 actors {local[2]:.1f} eval/s; model "
          f"{predict(1, args.batch, t, s, o_batch, o_share):.1f} and {predict(2, args.batch, t, s, o_batch, o_share):.1f}")

    print(f"{'simulated nodes':>16} {'measured eval/s':>16} {'model eval/s':>13} {'Ray system CPU':>15}")
    for n in args.nodes:
        cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0, "include_dashboard": False})
        for _ in range(n):
            cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        ray.init(address=cluster.address, log_to_driver=False, configure_logging=False)
        try:
            evaluator = RayEvaluator(args.env, n)
            evaluator(batches[0])
            used, start = system_cpu_seconds(), time.perf_counter()
            measured = measure_batches(evaluator, batches)
            busy = (system_cpu_seconds() - used) / (time.perf_counter() - start)
            evaluator.close()
        finally:
            ray.shutdown()
            cluster.shutdown()
        model = predict(n, args.batch, t, s, o_batch, o_share, cores)
        print(f"{n:16d} {measured:16.1f} {model:13.1f} {busy:14.2f} cores")

    print(f"{'cores':>6} {f'batch {args.batch}':>12} {'batch = cores':>14}   (predicted eval/s)")
    for n in (8, 64, 512):
        print(f"{n:6d} {predict(n, args.batch, t, s, o_batch, o_share):12.0f} {predict(n, n, t, s, o_batch, o_share):14.0f}")


if __name__ == "__main__":
    main()
