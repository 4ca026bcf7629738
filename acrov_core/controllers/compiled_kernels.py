"""The controller kernels compiled by numba (:mod:`acrov_core.controllers.kernel`): imported only by batches.

Each registered kernel is compiled from its own source: a copy of the function whose globals
name the compiled kernels instead of the Python ones (numba compiles a call to a kernel only if
the callee is compiled too), so the source stays one and callable as it is. The entry points
are compiled with their explicit signatures and closed to others: a call with other types is a
``TypeError`` at once, never a compilation in the middle of a loop.

numba's cache (``cache=True``) is :mod:`acrov_core.numba_cache`'s: one folder per user for these
sources, stamped with the hash of every compiled package's files, so an edit of a helper in another
file recompiles the entry points that inline it, and a new copy of the same sources (a clean
clone, an installed wheel) loads them instead of compiling them again.
"""

from __future__ import annotations

import inspect
import types
from typing import Any, Callable

from numba import njit

from acrov_core import numba_cache

__all__ = ["compile_all"]


Kernel = Callable[..., Any]


def _check_sources(kernels: list[Kernel]) -> None:
    """Every kernel lies in a package whose sources stamp the cache (else its edits would go unseen)."""
    for fn in kernels:
        if not numba_cache.covers(inspect.getfile(fn)):
            raise RuntimeError(f"kernel {fn.__qualname__} is in {inspect.getfile(fn)}, outside the packages whose "
                               "sources stamp the cache (acrov_core.numba_cache.COMPILED_PACKAGES)")


def _copy(fn: Callable[..., Any], namespace: dict[str, Any]) -> Callable[..., Any]:
    """``fn`` with ``namespace`` as its globals (its module's, the kernels replaced by compiled ones)."""
    clone = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
    clone.__qualname__, clone.__module__, clone.__doc__ = fn.__qualname__, fn.__module__, fn.__doc__
    return clone


def compile_all(kernels: list[Kernel], entries: dict[Kernel, str]) -> dict[str, Kernel]:
    """Every entry point compiled (from the cache when it is fresh), by name.

    Parameters
    ----------
    kernels : list of callable
        Every kernel, helpers and entry points (:data:`~acrov_core.controllers.kernel.KERNELS`).
    entries : dict
        Entry point -> its numba signature (:data:`~acrov_core.controllers.kernel.ENTRIES`).

    Returns
    -------
    dict
        Entry point name -> its numba dispatcher, closed to other signatures.
    """
    _check_sources(kernels)
    numba_cache.install()
    namespaces: dict[str, dict[str, Any]] = {}
    dispatchers: dict[Kernel, Any] = {}
    for fn in kernels:
        namespace = namespaces.setdefault(fn.__module__, dict(fn.__globals__))
        dispatchers[fn] = njit(cache=True, nogil=True)(_copy(fn, namespace))
    for namespace in namespaces.values():
        for name, value in list(namespace.items()):
            if isinstance(value, types.FunctionType) and value in dispatchers:
                namespace[name] = dispatchers[value]
    out = {}
    for fn, signature in entries.items():
        dispatcher = dispatchers[fn]
        dispatcher.compile(signature)
        dispatcher.disable_compile()
        out[fn.__name__] = dispatcher
    return out
