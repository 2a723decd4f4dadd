"""A motion is the same on every CPU: nothing that moves a figure goes through numpy's CPU-dispatched math.

numpy picks SIMD kernels for exp, log, power, sin, cos, tanh ... by the CPU it runs on, and on
AVX-512 they round otherwise in the last bits than the C library does. A motion is chaotic, so a
last bit becomes another motion: the shipped time-based controllers, recorded where numpy used
AVX-512's kernels for the rules' lag (``decay ** k``), replayed elsewhere as other motions (Rex's
third walk from 2.40 to 0.64, past its drift bar). The simulation path takes these functions from
``math`` instead (the C library's, correctly rounded in all but rare cases, as on every machine).
"""
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from bsr_gym import pretrained

DISPATCHED = ("exp", "expm1", "exp2", "log", "log1p", "log2", "log10", "power", "sin", "cos", "tan", "arcsin",
              "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh")
# one of each controller kind and engine path: time-based (after a prelude), sensor, mass-spring, a policy
MOTIONS = ("rex-walk-again", "rex-walk-sensor", "bob-biped", "jello-jump", "cujo-bound-robust", "linear-policy")


def trajectory_of(name: str) -> np.ndarray:
    """The centre of mass's path of a shipped motion, or (``linear-policy``) of a linear policy
    acting on Rex's filtered senses: the senses reach the motion continuously only through a policy."""
    if name == "linear-policy":
        env = gym.make("BSR/RexWalkPolicy-v0", policy="linear")
        x = np.random.default_rng(0).normal(0.0, 0.05, env.action_space.shape)
    else:
        shipped = pretrained.load(name)
        env, x = shipped.make(), shipped.x
    env.reset(seed=0)
    env.step(x)
    return np.asarray(env.unwrapped.last_trajectory.com)


@pytest.mark.parametrize("name", MOTIONS)
def test_a_motion_does_not_change_when_numpys_dispatched_math_is_off_in_the_last_digits(name, monkeypatch):
    """Every such numpy function off by a millionth when bsr_gym calls it (another CPU's kernel is
    off by an ulp or few, which the figure's discrete choices, a stimulus box or a float32 action,
    hide but for a rare one; a millionth shows any use): the motion is the same to the last bit
    (the task's score may use them: it reads the motion, it does not make it). scipy's own calls
    are left alone: its ``Rotation.align_vectors`` orients
    the rods' capsules once per body with numpy's sin (the shipped motions replay bit for bit on
    AVX-512 and AVX2 machines, so those inputs round alike; a new figure's may not)."""
    reference = trajectory_of(name)

    def off(function):
        def called(*args, **kwargs):
            value = function(*args, **kwargs)
            ours = sys._getframe(1).f_globals.get("__name__", "").startswith("bsr_gym")
            return value * (1 + 1e-6) if ours else value
        return called

    for function in DISPATCHED:
        monkeypatch.setattr(np, function, off(getattr(np, function)))
    np.testing.assert_array_equal(trajectory_of(name), reference)


def test_the_lags_decay_is_the_c_librarys_pow():
    """``**`` on arrays is numpy's dispatched power and cannot be patched: the rules' decay is pinned here."""
    import math

    from bsr_gym.controllers.schedule import first_order_lag

    commands = first_order_lag(np.array([0, 0, 0, 1, 1]), np.array([[1.0], [-1.0]]), np.array([0.1, 0.3]),
                               np.array([0.0]), 1 / 240)
    first, second = math.exp(-1 / 24), math.exp(-1 / 72)
    expected = [1 - math.pow(first, k) for k in (1, 2, 3)]
    expected += [-1 + (expected[-1] + 1) * math.pow(second, k) for k in (1, 2)]
    assert commands[:, 0].tolist() == expected


@pytest.mark.skipif("avx512f" not in open("/proc/cpuinfo").read() if os.path.exists("/proc/cpuinfo") else True,
                    reason="numpy dispatches AVX-512 kernels only on a CPU that has them")
def test_replays_are_bit_for_bit_with_numpys_avx512_kernels_switched_off():
    """Where the CPU has AVX-512: the shipped motions' fitnesses with numpy's AVX-512 kernels
    (default) and without them (``NPY_DISABLE_CPU_FEATURES``) are the same floats."""
    code = ("from bsr_gym import pretrained\n"
            f"for name in {MOTIONS[:-1]!r}:\n    print(repr(pretrained.load(name).replay()[0]))\n")
    runs = []
    for disabled in (None, "X86_V4 AVX512_ICL AVX512_SPR"):
        env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
        if disabled:
            env["NPY_DISABLE_CPU_FEATURES"] = disabled
        runs.append(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                                   check=True).stdout)
    assert runs[0] == runs[1]


def test_no_array_power_in_the_simulation_path():
    """The class the patched functions above cannot see: ``x ** array`` is numpy's dispatched
    power (it was the rules' decay, ``np.exp(-dt / tau) ** np.arange(...)``)."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "bsr_gym"
    found = [f"{path.relative_to(root)}:{n}: {line.strip()}"
             for folder in ("controllers", "sim", "envs") for path in sorted((root / folder).glob("*.py"))
             for n, line in enumerate(path.read_text().splitlines(), 1) if re.search(r"\*\*\s*np\.", line)]
    assert not found, found
