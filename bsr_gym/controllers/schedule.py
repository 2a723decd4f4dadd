"""Turning a time-based rule schedule into per-step commands, shared by all time-based BSRs."""
from __future__ import annotations

import math

import numpy as np


def first_order_lag(active: np.ndarray, targets: np.ndarray, taus: np.ndarray | float,
                    start: np.ndarray, dt: float) -> np.ndarray:
    """Commands that approach the active rule's targets at the rate of its time constant.

    ``active[k]`` is the rule active during step k, ``targets[r]`` its targets and ``taus[r]`` its
    time constant (or one for all). The command obeys
    ``c[k] = c[k-1] + (1 - exp(-dt / tau)) * (target - c[k-1])`` from ``c[-1] = start``, computed
    in closed form over each run of steps under one rule (no per-step Python loop).
    """
    taus = np.broadcast_to(np.asarray(taus, float), (len(targets),))
    commands = np.empty((len(active), targets.shape[1]))
    begins = np.flatnonzero(np.diff(active, prepend=-1))
    previous = np.asarray(start, float)
    for begin, end in zip(begins, np.append(begins[1:], len(active))):
        rule = active[begin]
        decay = powers(math.exp(-dt / taus[rule]), end - begin)
        commands[begin:end] = targets[rule] + (previous - targets[rule]) * decay[:, None]
        previous = commands[end - 1]
    return commands


def powers(rate: float, n: int) -> np.ndarray:
    """``rate ** k`` for k = 1..n by the C library's ``pow``, as on every machine: numpy's array
    ``**`` goes to SIMD kernels chosen by the CPU (AVX-512's round otherwise in the last bits,
    and a motion's chaos grows those into another motion)."""
    return np.array([math.pow(rate, k) for k in range(1, n + 1)])
