"""numba's on-disk cache for acrov_core, addressed by the compiled sources' content.

numba keys its cache on each source file's path and modification time and keeps it beside the
file: every copy of the same sources (a clean clone, a worktree, an installed wheel) compiles the
plant and the controller kernels afresh, about 30 s of CPU, and a kernel inlined into a caller
from another file could stay stale after that file's edit. Here every compiled function of the
packages in :data:`COMPILED_PACKAGES` is cached in one directory per user, named after the hash
of those packages' sources (their paths relative to ``acrov_core`` and their contents): any copy
of the same sources loads it, and any edit of any of them compiles them all again.

:func:`install` must run before the first ``njit(cache=True)`` of those packages (the compiled
modules call it at import). Imported only where numba is (the ``compiled`` extra).
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path
from typing import Any

from numba.core import caching
from platformdirs import user_cache_dir

__all__ = ["COMPILED_PACKAGES", "KEPT_VERSIONS", "covers", "sources_stamp", "cache_root", "prune", "install"]

#: The packages of acrov_core whose functions numba compiles (relative to acrov_core).
COMPILED_PACKAGES = ("plant", "controllers", "closed_loop")
#: Versions of the sources whose caches are kept (worktrees side by side, a branch switched back and forth).
KEPT_VERSIONS = 8

_PACKAGE_ROOT = Path(__file__).resolve().parent


def sources_stamp(root: Path = _PACKAGE_ROOT) -> str:
    """sha256 of the compiled packages' sources: each file's path relative to ``root`` and its bytes.

    Parameters
    ----------
    root : pathlib.Path
        The ``acrov_core`` folder (another copy of it in the tests).
    """
    digest = hashlib.sha256()
    for path in sorted(p for package in COMPILED_PACKAGES for p in (root / package).rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()


def cache_root() -> Path:
    """Where the caches of every version of the sources live: NUMBA_CACHE_DIR if set, else the user's cache."""
    explicit = os.environ.get("NUMBA_CACHE_DIR")
    return Path(explicit) / "acrov-compiled" if explicit else Path(user_cache_dir("acrov", appauthor=False)) / "numba"


class _State:
    stamp = ""
    directory = Path()


def _relative_source(py_file: str) -> Path | None:
    try:
        relative = Path(py_file).resolve().relative_to(_PACKAGE_ROOT)
    except ValueError:
        return None
    return relative if relative.parts and relative.parts[0] in COMPILED_PACKAGES else None


def covers(py_file: str) -> bool:
    """Whether the functions of ``py_file`` are cached here (it lies in one of :data:`COMPILED_PACKAGES`)."""
    return _relative_source(py_file) is not None


class _SharedLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """The compiled packages' functions, cached under the sources' stamp (one folder per package folder)."""

    def __init__(self, py_func: Any, py_file: str, relative: Path) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        # One folder per source folder: two modules of the same name (l1/law.py) never share a file name.
        self._cache_path = str(_State.directory / relative.parent)

    def get_cache_path(self) -> str:
        return self._cache_path

    def get_source_stamp(self) -> Any:
        return _State.stamp

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        relative = _relative_source(py_file)
        if relative is None or not _State.stamp:
            return None
        locator = cls(py_func, py_file, relative)
        try:
            locator.ensure_cache_path()  # type: ignore[no-untyped-call]
        except OSError:  # not writable: numba's own locators (beside the sources) take it
            return None
        return locator


def prune(root: Path, keep: Path) -> None:
    """Remove the caches of all but the :data:`KEPT_VERSIONS` newest versions of the sources."""
    try:
        versions = sorted((p for p in root.iterdir() if p.is_dir() and p != keep),
                          key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    for old in versions[KEPT_VERSIONS - 1:]:
        shutil.rmtree(old, ignore_errors=True)


def install() -> Path:
    """Cache the compiled packages' functions by their sources' stamp from now on; idempotent.

    Returns
    -------
    pathlib.Path
        The cache directory of these sources.
    """
    if not _State.stamp:
        _State.stamp = sources_stamp()
        _State.directory = cache_root() / _State.stamp[:24]
        try:
            _State.directory.mkdir(parents=True, exist_ok=True)
            os.utime(_State.directory)  # the newest in use, for the pruning
        except OSError:  # no writable cache folder: the locator declines, numba's own take over
            return _State.directory
        prune(_State.directory.parent, _State.directory)
        classes: list[Any] = caching.CacheImpl._locator_classes
        if _SharedLocator not in classes:
            classes.insert(0, _SharedLocator)
    return _State.directory
