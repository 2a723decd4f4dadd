"""The machine a record was made on, and how to make a new process compute as it did.

A run is bit for bit the same for the same seed on one machine, whatever its cores (CMA-ES's BLAS
and the agents' torch run on one thread: tests/test_optimizers.py). Across machines the simulators, the
searches and the agents still agree to the bit, with two exceptions, both in CMA-ES (pycma), which
feeds every last bit back into its step size and its covariance:

- numpy picks its ufuncs' implementation at import by the CPU's SIMD level, and its AVX-512
  (``X86_V4``) exponentials and logarithms round some results differently in the last bit from
  its AVX2 (``X86_V3``) ones (``NPY_DISABLE_CPU_FEATURES`` takes a wider machine down);
- OpenBLAS picks its kernels by CPU (``OPENBLAS_CORETYPE`` names them), and kernels sum in
  different orders.

A record names both (``numpy_simd``, ``blas``); :func:`environment_for` gives the variables a
new process needs to compute as the record's machine did, and :func:`numerics` in that process
says whether this CPU could.
"""
from __future__ import annotations

import os
import platform

X86_LEVELS = ("X86_V2", "X86_V3", "X86_V4")  # each implies the ones before it


def _features() -> dict[str, bool]:
    try:
        from numpy._core._multiarray_umath import __cpu_features__
    except ImportError:  # numpy 1
        from numpy.core._multiarray_umath import __cpu_features__
    return dict(__cpu_features__)


def numpy_simd() -> str:
    """The widest x86 level numpy dispatches to in this process (``"X86_V3"`` is AVX2,
    ``"X86_V4"`` AVX-512), or the architecture's name elsewhere (``"aarch64"``)."""
    features = _features()
    levels = [level for level in X86_LEVELS if features.get(level)]
    return levels[-1] if levels else platform.machine()


def blas_kernels() -> str:
    """The kernels of the BLAS numpy calls in this process (OpenBLAS's ``"Haswell"``,
    ``"SkylakeX"``, ...; ``"?"`` where threadpoolctl cannot tell)."""
    import numpy  # noqa: F401  (its BLAS is loaded with it)
    from threadpoolctl import threadpool_info

    kernels = sorted({lib.get("architecture") or "?" for lib in threadpool_info() if lib["user_api"] == "blas"})
    return ",".join(kernels) or "?"


def numerics() -> dict[str, str]:
    """What sets the last bits of an optimizer's arithmetic in this process."""
    return {"numpy_simd": numpy_simd(), "blas": blas_kernels()}


def this_machine() -> dict[str, str]:
    """What a record says of the machine that made it."""
    return {"machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.system()}", **numerics()}


def environment_for(made: dict) -> dict[str, str]:
    """The variables a new process needs to compute as the machine that made a record did
    (``made``: the record's ``numpy_simd`` and ``blas``). Where this CPU cannot (it is narrower, or
    lacks the kernels' instructions, and OpenBLAS then falls back to others), :func:`numerics` in
    that process differs from ``made``'s."""
    environment = {}
    if numpy_simd() == "X86_V4" and made.get("numpy_simd") == "X86_V3":
        wider = [name for name, on in _features().items() if on and (name.startswith("AVX512") or name == "X86_V4")]
        environment["NPY_DISABLE_CPU_FEATURES"] = " ".join(wider)
    if made.get("blas", "?") != "?" and "," not in made["blas"]:
        environment["OPENBLAS_CORETYPE"] = made["blas"]
    return environment
