"""Controller kernels: one source of each law's per-period arithmetic, run interpreted or compiled.

A kernel is a plain Python function over float64 numpy arrays (the law's parameters and state)
and floats, written in the subset of Python that numba compiles: no objects, no exceptions,
no containers but arrays. :func:`kernel` registers a helper, :func:`entry` an entry point with
its numba signature; both return the function unchanged, so this module and the kernels import
no numba and a controller runs them as they are (the server, one ``acrov run``).

:func:`compiled` gives the same functions compiled by numba
(:mod:`acrov_core.controllers.compiled_kernels`, imported at the first call): the entry points
with their explicit signatures and numba's on-disk cache, so only the first process on a
machine compiles them, and none of them compiles while a loop runs. Compiled without fast-math,
a kernel performs the very operations of the interpreted one in the same order: the same floats
(``tests/core/controllers/test_kernel_identity.py``).

A controller owns its arrays and a :class:`Kernels` table, interpreted by default;
:meth:`~acrov_core.controllers.base.Controller.use_compiled_kernels` swaps it for the compiled one
(the simulation does it when its plant runs on the compiled engine).
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any, Callable, TypeVar

__all__ = ["kernel", "entry", "KERNELS", "ENTRIES", "Kernels", "interpreted", "compiled", "py_min", "py_max"]

F = TypeVar("F", bound=Callable[..., Any])

#: Every registered kernel function, in registration order (helpers and entry points).
KERNELS: list[Callable[..., Any]] = []
#: Entry point -> its numba signature (compiled eagerly, then closed to new signatures).
ENTRIES: dict[Callable[..., Any], str] = {}


def kernel(fn: F) -> F:
    """Register ``fn`` as a kernel helper (compiled lazily into the entry points that call it); once."""
    if fn not in KERNELS:
        KERNELS.append(fn)
    return fn


def entry(signature: str) -> Callable[[F], F]:
    """Register an entry point called from Python, with its numba ``signature`` (e.g. ``"void(float64[::1])"``)."""
    def register(fn: F) -> F:
        kernel(fn)
        ENTRIES[fn] = signature
        return fn
    return register


class Kernels(SimpleNamespace):
    """A table of kernel functions by name: ``table.pid_step(...)``, interpreted or compiled."""

    compiled: bool

    def __getattr__(self, name: str) -> Any:  # for mypy: the table's entries are set at run time
        raise AttributeError(name)


def _table(functions: dict[str, Callable[..., Any]], *, is_compiled: bool) -> Kernels:
    table = Kernels(**functions)
    table.compiled = is_compiled
    return table


_interpreted: Kernels | None = None
_compiled: Kernels | None = None


def interpreted() -> Kernels:
    """The entry points as the Python functions they are."""
    global _interpreted
    if _interpreted is None or len(vars(_interpreted)) != len(ENTRIES) + 1:
        _interpreted = _table({fn.__name__: fn for fn in ENTRIES}, is_compiled=False)
    return _interpreted


def compiled() -> Kernels:
    """The entry points compiled by numba (loaded from its cache after the first time on a machine).

    Raises
    ------
    ModuleNotFoundError
        If numba is not installed (the optional extra ``acrov[compiled]``).
    """
    global _compiled
    if _compiled is None or len(vars(_compiled)) != len(ENTRIES) + 1:
        from .compiled_kernels import compile_all

        _compiled = _table(compile_all(KERNELS, ENTRIES), is_compiled=True)
    return _compiled


@kernel
def py_min(a: float, b: float) -> float:
    """Python's ``min(a, b)`` for floats: ``a`` unless ``b`` is smaller (NaN as CPython orders it)."""
    return b if b < a else a


@kernel
def py_max(a: float, b: float) -> float:
    """Python's ``max(a, b)`` for floats: ``a`` unless ``b`` is larger (NaN as CPython orders it)."""
    return b if b > a else a
