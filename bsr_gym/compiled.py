"""numba kernels compiled, and numba imported, only when one is first called, by one process at a time.

Importing numba costs about 0.3 s, and every command, worker and script that imports bsr-gym
paid it, though most never run a compiled kernel (a time-based rod figure, a search's driver, a
refused command line). :func:`njit` is ``numba.njit`` deferred to the first call: then every
kernel of the function's module becomes a numba dispatcher, compiled code calling another kernel
finds the dispatcher, and Python calls go through a stand-in (a closure call more).

Compiling the mass-spring engine takes about 14 s of one core; numba caches the result next to
the source (``cache=True``). So that workers started together on a fresh install do not all
compile it, a kernel's first call holds a lock file beside numba's cache: the first process
compiles and writes the cache, the others wait and then load it.
"""
from __future__ import annotations

import contextlib
import functools
import os
import types
from pathlib import Path
from typing import Any, Callable, Iterator

_PENDING: dict[str, list[tuple[Callable, dict[str, Any], list]]] = {}  # module -> kernels not yet made dispatchers


def njit(**options: Any) -> Callable[[Callable], Callable]:
    """``numba.njit(**options)``, applied at the first call of any kernel of the function's module."""
    def deferred(function: Callable) -> Callable:
        made: list = []  # [its dispatcher], once the module's kernels are made
        _PENDING.setdefault(function.__module__, []).append((function, options, made))

        @functools.wraps(function)
        def stand_in(*args: Any) -> Any:
            if len(made) > 1:  # [its dispatcher, True]: called before
                return made[0](*args)
            if not made:
                _dispatchers(function.__module__)
            with _compile_lock(function):  # its first call: compiled, or loaded from numba's cache
                result = made[0](*args)
            made.append(True)
            return result

        stand_in.py_func = function  # as a numba dispatcher has it
        return stand_in
    return deferred


def _dispatchers(module: str) -> None:
    """Every pending kernel of ``module`` as a numba dispatcher, compiled against a copy of the
    module's namespace in which the other kernels are dispatchers (numba cannot call a stand-in)."""
    pending = _PENDING.pop(module, ())
    if not pending:
        return
    import numba

    namespace = dict(pending[0][0].__globals__)
    for function, options, made in pending:
        twin = types.FunctionType(function.__code__, namespace, function.__name__, function.__defaults__,
                                  function.__closure__)
        twin.__qualname__, twin.__module__, twin.__doc__ = function.__qualname__, function.__module__, function.__doc__
        made.append(numba.njit(**options)(twin))
        namespace[function.__name__] = made[0]


@contextlib.contextmanager
def _compile_lock(function: Callable) -> Iterator[None]:
    """An exclusive lock on a file in the ``__pycache__`` beside the kernel's source, where numba
    keeps its cache; no lock where that folder cannot be written (or on a system without flock)."""
    try:
        import fcntl

        folder = Path(function.__code__.co_filename).parent / "__pycache__"
        folder.mkdir(exist_ok=True)
        handle = os.open(folder / f"{Path(function.__code__.co_filename).stem}.numba-compile.lock", os.O_CREAT | os.O_RDWR,
                         0o644)
    except (ImportError, OSError):
        yield
        return
    try:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield
    finally:
        os.close(handle)  # closing releases the lock
