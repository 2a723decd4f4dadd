"""The machine a record was made on, and how to make numpy compute here as it did there.

A run is bit for bit the same for the same seed on one machine. Across machines the simulators,
the searches and the SB3 agents still agree to the bit, with one exception: numpy picks its
ufuncs' implementation at import by the CPU's SIMD level, and its AVX-512 (``X86_V4``)
transcendental functions round some results differently in the last bit from its AVX2
(``X86_V3``) ones. CMA-ES (pycma) feeds them back into its step size, so its curves differ by
about 1e-10 between the two. A record names the level it was made at (``numpy_simd``); numpy's
own ``NPY_DISABLE_CPU_FEATURES`` takes a wider machine down to it.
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


def this_machine() -> dict[str, str]:
    """What a record says of the machine that made it."""
    return {"machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.system()}", "numpy_simd": numpy_simd()}


def numpy_at(level: str) -> dict[str, str] | None:
    """The environment a new process needs for numpy to compute as at ``level`` here: ``{}`` if it
    already does, ``{"NPY_DISABLE_CPU_FEATURES": ...}`` to take an AVX-512 machine down to AVX2, and
    None if it cannot (it is narrower, of another architecture, or the step is not V4 to V3: the
    only one whose features have been seen to change a result)."""
    here = numpy_simd()
    if here == level:
        return {}
    if (here, level) != ("X86_V4", "X86_V3"):
        return None
    wider = [name for name, on in _features().items() if on and (name.startswith("AVX512") or name == "X86_V4")]
    return {"NPY_DISABLE_CPU_FEATURES": " ".join(wider)}
