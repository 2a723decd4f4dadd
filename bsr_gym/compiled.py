"""numba kernels compiled, and numba imported, only when one is first called.

Importing numba costs about 0.3 s. Every command, worker process and script that imports
bsr-gym paid it, though most never run a compiled kernel (a time-based rod figure, a search's
driver, a refused command line). :func:`njit` is ``numba.njit`` deferred: the first call of any
kernel of a module makes every kernel of that module a numba dispatcher (so kernels that call
one another inside compiled code find each other compiled) and puts it in the module's
namespace in place of the stand-in; later calls through a name imported before then go through
the stand-in, one dictionary lookup more.
"""
from __future__ import annotations

import functools
from typing import Any, Callable

_PENDING: dict[str, list[tuple[Callable, dict[str, Any]]]] = {}  # module -> its kernels not yet made dispatchers


def njit(**options: Any) -> Callable[[Callable], Callable]:
    """``numba.njit(**options)``, applied at the first call of any kernel of the function's module."""
    def deferred(function: Callable) -> Callable:
        _PENDING.setdefault(function.__module__, []).append((function, options))

        @functools.wraps(function)
        def stand_in(*args: Any) -> Any:
            _compile(function.__module__)
            return function.__globals__[function.__name__](*args)

        stand_in.py_func = function  # as a numba dispatcher has it
        return stand_in
    return deferred


def _compile(module: str) -> None:
    pending = _PENDING.pop(module, ())
    if pending:
        import numba

        for function, options in pending:
            function.__globals__[function.__name__] = numba.njit(**options)(function)
