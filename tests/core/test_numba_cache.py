"""The compiled code's cache is addressed by the sources' content (acrov_core/numba_cache.py)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

pytest.importorskip("numba")

from acrov_core import numba_cache  # noqa: E402
import acrov_core.controllers.registry  # noqa: E402,F401  (registers every controller's kernels)
from acrov_core.controllers.kernel import compiled  # noqa: E402

CORE = Path(numba_cache.__file__).resolve().parent


def _copy_compiled_packages(to: Path) -> Path:
    for package in numba_cache.COMPILED_PACKAGES:
        shutil.copytree(CORE / package, to / package, ignore=shutil.ignore_patterns("__pycache__"))
    return to


def test_two_copies_of_the_same_sources_share_a_stamp_and_an_edit_changes_it(tmp_path: Path) -> None:
    one = _copy_compiled_packages(tmp_path / "clone-a" / "acrov_core")
    other = _copy_compiled_packages(tmp_path / "elsewhere" / "b" / "acrov_core")
    assert numba_cache.sources_stamp(one) == numba_cache.sources_stamp(other) == numba_cache.sources_stamp()
    helper = other / "controllers" / "projection.py"  # a helper inlined into other files' entry points
    helper.write_text(helper.read_text() + "\n")
    assert numba_cache.sources_stamp(other) != numba_cache.sources_stamp(one)


def test_the_compiled_packages_are_covered_and_the_rest_is_not() -> None:
    assert numba_cache.covers(str(CORE / "closed_loop" / "compiled_plant.py"))
    assert numba_cache.covers(str(CORE / "controllers" / "l1" / "law.py"))
    assert numba_cache.covers(str(CORE / "plant" / "kinematics.py"))
    assert not numba_cache.covers(str(CORE / "analysis" / "margins.py"))
    assert not numba_cache.covers("/elsewhere/controllers/pid.py")


def test_the_kernels_are_cached_under_the_sources_stamp_not_beside_them() -> None:
    compiled()
    folder = numba_cache.install()
    assert folder.name == numba_cache.sources_stamp()[:24]
    indexes = {p.name.split("-")[0] for p in (folder / "controllers").glob("*.nbi")}
    assert {"pid.pid_step", "nasf.nasf_step"} <= indexes
    assert {p.name.split("-")[0] for p in (folder / "controllers" / "l1").glob("*.nbi")} >= {"family.l1_family_step"}
    assert not list((CORE / "controllers").glob("__pycache__/*.nbi"))


def test_pruning_keeps_the_newest_versions_and_the_one_in_use(tmp_path: Path) -> None:
    versions = []
    for age in range(numba_cache.KEPT_VERSIONS + 3):
        folder = tmp_path / f"v{age}"
        folder.mkdir()
        os.utime(folder, (1_000_000 - age, 1_000_000 - age))  # v0 the newest
        versions.append(folder)
    in_use = versions[-1]  # the oldest, but in use
    numba_cache.prune(tmp_path, in_use)
    kept = sorted(p.name for p in tmp_path.iterdir())
    assert kept == sorted([f"v{i}" for i in range(numba_cache.KEPT_VERSIONS - 1)] + [in_use.name])
