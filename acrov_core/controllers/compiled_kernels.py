"""The controller kernels compiled by numba (:mod:`acrov_core.controllers.kernel`): imported only by batches.

Each registered kernel is compiled from its own source: a copy of the function whose globals
name the compiled kernels instead of the Python ones (numba compiles a call to a kernel only if
the callee is compiled too), so the source stays one and callable as it is. The entry points
are compiled with their explicit signatures and closed to others: a call with other types is a
``TypeError`` at once, never a compilation in the middle of a loop.

numba's cache (``cache=True``) keeps the machine code beside the sources in ``__pycache__``.
It checks only the file of the function it caches, so an entry point would keep the old code of
a helper edited in another file: the locators of :func:`_stamped` stamp every kernel's cache with
the hash of all kernel source files instead, and any edit of any of them recompiles them all.
"""

from __future__ import annotations

import hashlib
import inspect
import types
from pathlib import Path
from typing import Any, Callable

from numba import njit
from numba.core import caching

__all__ = ["compile_all", "kernel_sources_stamp"]


Kernel = Callable[..., Any]


def kernel_sources_stamp(kernels: list[Kernel]) -> str:
    """sha256 of every file that holds one of ``kernels`` (their names and contents, sorted by path)."""
    digest = hashlib.sha256()
    for path in sorted({inspect.getfile(fn) for fn in kernels}):
        digest.update(path.encode())
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


class _KernelSources:
    """The kernel files and their joint stamp, shared by the locators below."""

    files: frozenset[str] = frozenset()
    stamp = ""


def _stamped(base: type[Any]) -> type[Any]:
    """numba's locator ``base`` for the kernel files only, stamped with all kernel sources."""

    class Locator(base):  # type: ignore[misc]
        def get_source_stamp(self) -> Any:
            return _KernelSources.stamp

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if py_file not in _KernelSources.files:
                return None
            return super().from_function(py_func, py_file)

    Locator.__name__ = Locator.__qualname__ = f"Kernel{base.__name__}"
    return Locator


#: numba's own order: NUMBA_CACHE_DIR when set, else beside the sources, else the user's cache.
_LOCATORS = tuple(_stamped(base) for base in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator,
                                                 caching.UserWideCacheLocator))


def _install_locator(kernels: list[Kernel]) -> None:
    _KernelSources.files = frozenset(inspect.getfile(fn) for fn in kernels)
    _KernelSources.stamp = kernel_sources_stamp(kernels)
    classes = caching.CacheImpl._locator_classes
    for locator in reversed(_LOCATORS):
        if locator not in classes:
            classes.insert(0, locator)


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
    _install_locator(kernels)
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
