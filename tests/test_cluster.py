"""Searches on Ray: actors that survive their process's and their node's death, batches cut into
plays of scenarios, and the same results whatever ran them."""
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from bsr_gym import optimizers
from bsr_gym.optimizers.evaluation import BatchPlan, ProcessEvaluator, SerialEvaluator
from bsr_gym.optimizers.ray_evaluation import RayEvaluator

from .conftest import evaluate_killing_a_worker

pytestmark = pytest.mark.xdist_group("ray")  # one pytest worker starts the local Ray clusters, one at a time

JUMP = "BSR/MrJelloJump-v0"
REX_SCENARIOS = {"n_steps": 120, "scenarios": [{"horizon": 0.4}, {"start_speed": 0.3, "start_direction": 90.0},
                                                {"pushes": [{"time": 0.2, "velocity": [0.3, 0.0, 0.0]}]}],
                 "aggregate": "min"}


def test_an_unreachable_cluster_is_refused_at_once_and_leaves_no_folder(tmp_path):
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        ray.shutdown()
    start = time.perf_counter()
    for address, message in (("127.0.0.1:1", "nothing answers at the Ray address"), ("nonsense", "not HOST:PORT")):
        with pytest.raises(ValueError, match=message):
            optimizers.optimize(JUMP, "cmaes", budget=4, executor="ray", address=address, out=tmp_path / "run")
        assert not (tmp_path / "run").exists()
    assert time.perf_counter() - start < 30  # not ray.init's minutes of retries


@pytest.mark.parametrize("size, parts, scenarios", [(1, 4, 0), (7, 3, 0), (20, 2, 3), (3, 16, 5), (5, 5, 24)])
def test_a_batch_plan_covers_every_evaluation_or_play_once_in_order(size, parts, scenarios):
    plan = BatchPlan(parts, scenarios)
    batch = np.arange(size, dtype=float)[:, None] * np.ones((1, 4))
    shares = plan.shares(batch)
    assert 1 <= len(shares) <= parts
    if scenarios <= 1:
        rows = [first + i for first, vectors, _ in shares for i in range(len(vectors))]
        assert rows == list(range(size))
    else:
        plays = [(first + i, k) for first, vectors, plays in shares for i, k in plays]
        assert plays == [(i, k) for i in range(size) for k in range(scenarios)]
        for first, vectors, mine in shares:  # each share carries exactly the candidates its plays need
            assert {i for i, _ in mine} == set(range(len(vectors)))
            np.testing.assert_array_equal(vectors[:, 0], np.arange(first, first + len(vectors)))


def test_scenarios_split_among_workers_give_the_serial_evaluation():
    """A batch of 3 candidates of 3 scenarios is 9 plays on 2 workers; put back together they are the
    env's own evaluations: the aggregate, and every per-scenario entry of the info."""
    batch = np.random.default_rng(0).uniform(-1, 1, (3, 87))
    serial_f, serial_i = SerialEvaluator("BSR/RexWalk-v0", REX_SCENARIOS)(batch)
    evaluator = ProcessEvaluator("BSR/RexWalk-v0", 2, REX_SCENARIOS)
    try:
        assert evaluator.plan.scenarios == 3
        split_f, split_i = evaluator(batch)
    finally:
        evaluator.close()
    assert split_f == serial_f
    for a, b in zip(split_i, serial_i):
        assert a.keys() == b.keys() and a["steps"] == b["steps"] and a["diverged"] == b["diverged"]
        for key in b["scenarios"]:
            np.testing.assert_array_equal(a["scenarios"][key], b["scenarios"][key])


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        ray.shutdown()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def test_ray_actors_give_the_serial_result_however_the_batch_is_cut(local_ray):
    batch = np.random.default_rng(1).uniform(-1, 1, (13, 250))
    expected = SerialEvaluator(JUMP, {"n_steps": 120})(batch)[0]
    for shares_per_worker in (1, 3):
        evaluator = RayEvaluator(JUMP, 2, {"n_steps": 120}, shares_per_worker=shares_per_worker)
        try:
            assert evaluator(batch)[0] == expected
        finally:
            evaluator.close()


def test_a_ray_actor_killed_mid_batch_is_restarted_and_its_share_run_again(local_ray):
    batch = np.random.default_rng(2).uniform(-1, 1, (24, 250))
    expected = SerialEvaluator(JUMP)(batch)[0]
    evaluator = RayEvaluator(JUMP, 2)
    try:
        fitness, victim = evaluate_killing_a_worker(evaluator, batch, 0.15)  # 0.35 s of work per actor
        assert fitness == expected
        assert victim not in evaluator.pids()  # a new process took its place
        assert evaluator(batch[:4])[0] == expected[:4]
    finally:
        evaluator.close()


def _actor_raylets() -> set[int]:
    """Process ids of the raylets whose nodes host an EnvWorker actor (an actor's parent process)."""
    raylets = set()
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and b"EnvWorker" in (entry / "cmdline").read_bytes():
                raylets.add(int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]))
        except OSError:
            continue
    return raylets


@pytest.mark.long
def test_a_search_survives_a_simulated_node_dying_with_the_undisturbed_result():
    """Three one-CPU nodes (separate raylets on this machine), two actors; the node of one of them
    is killed mid-run. The actor restarts on the spare node and the run ends as an undisturbed one."""
    ray = pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    if ray.is_initialized():
        ray.shutdown()
    kwargs = dict(budget=120, seed=4, env_kwargs={"n_steps": 300}, batch_size=12, initial=12, population=6)
    undisturbed = optimizers.optimize(JUMP, "sphc", workers=1, **kwargs)
    # Ray marks a silent node dead after 5 missed health checks 3 s apart; a local cluster's checks
    # answer in microseconds, so 3 missed 0.5 s apart detect the same death 13 s sooner
    detect_fast = {"health_check_period_ms": 500, "health_check_timeout_ms": 500, "health_check_failure_threshold": 3}
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0, "include_dashboard": False,
                                                            "_system_config": detect_fast})
    nodes = [cluster.add_node(num_cpus=1) for _ in range(3)]
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, log_to_driver=False, configure_logging=False)
    killed, gone, after = [], threading.Event(), []

    def kill(node):
        cluster.remove_node(node, allow_graceful=False)
        gone.set()

    def kill_a_node_with_an_actor(optimizer, history):
        if not killed and len(history) >= 24:
            hosts = _actor_raylets()
            victim = next(n for n in nodes if n.all_processes["raylet"][0].process.pid in hosts)
            threading.Thread(target=kill, args=(victim,)).start()
            killed.append(victim)
        elif gone.is_set() and not after:
            after.append(len(history))  # the node was gone while the search still had batches to run

    try:
        result = optimizers.optimize(JUMP, "sphc", workers=2, executor="ray", callback=kill_a_node_with_an_actor,
                                     **kwargs)
    finally:
        ray.shutdown()
        cluster.shutdown()
    assert killed and after and after[0] < kwargs["budget"]
    np.testing.assert_array_equal(result.history["fitness"], undisturbed.history["fitness"])
    np.testing.assert_array_equal(result.best_x, undisturbed.best_x)


def test_every_cpu_of_the_cluster_is_a_worker_by_default(local_ray):
    evaluator = RayEvaluator(JUMP, None, {"n_steps": 60})
    try:
        assert evaluator.workers == 2 and len(evaluator.actors) == 2
    finally:
        evaluator.close()
    time.sleep(0.5)  # the killed actors give their CPUs back
