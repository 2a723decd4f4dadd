"""Every benchmark script still runs: each at its smallest size, as a user runs it (a process of its
own, forked from one that has done the imports; its folder first on the path), ending with exit status 0. The figures are not checked here
(a shared machine's timings are noise at these sizes); a script that no longer starts is caught.
Two broke unseen when studies/rl_vs_evolution/rl_study.py was split in three files."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from . import cli_process

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"

# script -> its arguments at the smallest size that still runs every part of it
SMOKE = {
    "backend_agreement": ["--random", "2", "--searched", "2", "--budget", "20", "--tasks", "jump"],
    "bench_agent_cost": ["--agent-steps", "8", "--warm-up", "16"],
    "bench_articulated": ["--evaluations", "1"],
    "bench_backends": ["--seconds", "0.2", "--rounds", "1", "--envs", "BSR/MrJelloJump-v0"],
    "bench_biped": ["--evaluations", "1"],
    "bench_bsr_bench": ["--fraction", "0.002"],
    "bench_mr_jello": ["--evaluations", "1"],
    "bench_mujoco": ["--repeat", "1", "--only", "rex-walk"],
    "bench_per_step": ["--episodes", "1"],
    "bench_read_actuate": ["--calls", "100", "--rounds", "1"],
    "bench_scenarios": ["--k", "2", "--repeats", "1", "--horizon", "1"],
    "bench_sensor": ["--evaluations", "1"],
    "bench_startup": ["--rounds", "1", "--budget", "4"],
    "bench_render": ["--frames", "1"],
    "bench_studio": ["--repeats", "1", "--cases", "extended"],
    "bench_suite": ["--workers", "1", "tests/test_metrics.py"],
    "bench_vec_env": ["--steps", "200", "--n-envs", "2"],
    "bench_workers": ["--evaluations", "4", "--batch", "2", "--rounds", "1"],
    "blas_agreement": ["--kernels", "machine", "--only", "jello-jump", "rex-walk", "bob-biped"],
    "cluster_scaling": ["--batches", "1", "--nodes", "1", "--batch", "2"],
    "mujoco_agreement": ["--random", "2", "--searched", "2", "--search", "20", "--only", "rex-walk"],
    "mujoco_lattice": [],
    "probe_pybullet_contact": [],
    "suite_targets": ["quick"],
    "twin_versions": ["--steps", "64", "--rollout", "32"],
}
RAY = {"bench_workers", "cluster_scaling"}  # local Ray clusters, one at a time with the other Ray tests
LONG = {"bench_studio", "bench_vec_env", "bench_agent_cost", *RAY}


def _marks(script: str) -> list:
    return ([pytest.mark.xdist_group("ray")] if script in RAY else []) + ([pytest.mark.long] if script in LONG else [])


def test_every_benchmark_script_has_a_smoke_size():
    scripts = {p.stem for p in BENCHMARKS.glob("*.py")}
    assert scripts == set(SMOKE), f"give each benchmark its smallest arguments here: {scripts ^ set(SMOKE)}"


@pytest.mark.parametrize("script", [pytest.param(s, marks=_marks(s)) for s in SMOKE])
def test_a_benchmark_runs_at_its_smallest_size(script, tmp_path):
    if script == "bench_studio" and not (shutil.which("chromium") or shutil.which("chromium-browser")):
        pytest.skip("no Chromium here (Debian: apt-get install chromium); .ci/run installs it where it can")
    done = cli_process.python(BENCHMARKS / f"{script}.py", *SMOKE[script], cwd=tmp_path, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip(), "a benchmark prints its figures"
    assert not any(tmp_path.iterdir()), "a benchmark writes nothing where it is run from"
