"""Uploaded plans kept in the data folder (``DATA_DIR/trajectories/ID.json``), so that they outlive the server.

One file per plan, holding exactly what ``GET /api/trajectories/{id}`` answers: the summary
(``id``, ``name``, ``created``, ...) and the plan in the core's JSON schema (``trajectory``).
A file is written whole or not at all (a hidden temporary file in the same folder, flushed,
then :func:`os.replace`), so a server killed mid-write leaves the previous state, never half a
plan. The worker that parses an upload writes it under a hidden pending name
(``.ID.json.pending``), and the web side gives it its real name (:func:`commit_plan_file`) only
once the plan is in the store: an upload whose client went away, or that the store refused,
leaves at most a pending file, which the next start deletes, never a plan nobody was told of. At start every file is read again and checked as an upload is (the schema, then the
feasibility under the current vehicle and depth limits); one that no longer passes is skipped
with the reason, never a crash.

Who calls what, and where: writing runs in a worker process (:func:`parse_and_save`,
:func:`scan_and_save`: encoding a 100 000-point plan holds the interpreter lock for a tenth of
a second), reading at start before the control loop runs, committing and deleting in a thread of the web side.
The control loop never touches these files.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from acrov_core.trajectories import DamScanParams, Trajectory
from acrov_core.trajectories.schema import describe_validation_error
from acrov_server.control.store import SCENARIO_TRAJECTORY_ID, StoredPlan

from .work import Limits, PlanArrays, Refused, check_plan, encode_plan, parse_plan, scan_plan

__all__ = ["PlanSave", "PlanFileError", "LoadedPlans", "PlanFilesRecheck", "MAX_FILE_BYTES", "plan_file",
           "pending_plan_file", "write_plan_file", "commit_plan_file", "remove_plan_files", "read_plan_file",
           "load_plan_files", "recheck_plan_files", "parse_and_save", "scan_and_save"]

#: A plan file larger than this is not read (an upload is at most 16 MB and 100 000 points; its
#: file, with every float written round-trip exact, about 9 MB) [bytes].
MAX_FILE_BYTES = 32 * 1024 * 1024
#: What a plan id may be (``secrets.token_hex`` ids, or a name a user gave a file by hand): it
#: is a file name, so no separators, no dots.
_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")


class PlanFileError(ValueError):
    """A plan file that cannot be loaded; the message says why (it is skipped, never fatal)."""


@dataclass(frozen=True, slots=True)
class PlanSave:
    """Where and as what a plan is saved: its folder, and the id and creation time it is stored with."""

    folder: Path
    id: str
    created: float


@dataclass(slots=True)
class LoadedPlans:
    """What :func:`load_plan_files` found: the plans that passed (oldest first) and the files skipped."""

    plans: list[StoredPlan] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # "NAME.json: why"
    discarded: list[str] = field(default_factory=list)  # leftovers of uploads never stored (pending files)


@dataclass(slots=True)
class PlanFilesRecheck:
    """What :func:`recheck_plan_files` found of the files the start skipped or left unloaded."""

    loadable: list[StoredPlan] = field(default_factory=list)  # fixed by hand: they pass now
    skipped: list[str] = field(default_factory=list)  # still there and still failing, "NAME.json: why"
    unloaded: list[str] = field(default_factory=list)  # ids whose files are still there


def plan_file(folder: Path, plan_id: str) -> Path:
    """The file of plan ``plan_id`` in ``folder``."""
    return folder / f"{plan_id}.json"


def pending_plan_file(folder: Path, plan_id: str) -> Path:
    """The file of plan ``plan_id`` while its upload is not yet in the store (hidden, never loaded)."""
    return folder / f".{plan_id}.json.pending"


def write_plan_file(folder: Path, plan: StoredPlan, *, pending: bool = False) -> Path:
    """Write ``plan`` to ``folder`` atomically (temporary file, then :func:`os.replace`); its path.

    ``pending``: under :func:`pending_plan_file`'s name, for :func:`commit_plan_file` to name it.
    Raises OSError when the folder cannot be made or written (the temporary file is removed).
    """
    folder.mkdir(parents=True, exist_ok=True)
    body = encode_plan(plan.summary(), plan.interpolation.value, plan.t_s, plan.depth_m, plan.pitch_rad)
    final = pending_plan_file(folder, plan.id) if pending else plan_file(folder, plan.id)
    temporary = folder / f".{plan.id}.json.tmp"  # hidden, and not *.json: never loaded
    try:
        with open(temporary, "wb") as fh:
            fh.write(body)
            fh.flush()
            os.fsync(fh.fileno())  # the bytes on the disk before the name points at them
        os.replace(temporary, final)
    except OSError:
        temporary.unlink(missing_ok=True)
        raise
    return final


def commit_plan_file(folder: Path, plan_id: str) -> str | None:
    """Give a stored plan's pending file its real name (one rename); the problem, or None."""
    try:
        os.replace(pending_plan_file(folder, plan_id), plan_file(folder, plan_id))
    except OSError as exc:
        return f"{folder}: {exc.strerror or exc}"
    return None


def remove_plan_files(folder: Path, plan_ids: list[str]) -> list[str]:
    """Delete the files of ``plan_ids``, pending or not (absent ones are no error); the problems, one line each."""
    problems = []
    for plan_id in plan_ids:
        for path in (plan_file(folder, plan_id), pending_plan_file(folder, plan_id)):
            try:
                path.unlink(missing_ok=True)
            except OSError as exc:
                problems.append(f"{path.name}: {exc.strerror or exc}")
    return problems


def _saved(result: PlanArrays | Refused, save: PlanSave) -> PlanArrays | Refused:
    """``result`` written to ``save.folder`` when it is a plan; a write that fails is told in ``save_error``."""
    if isinstance(result, Refused):
        return result
    plan = StoredPlan(save.id, result.name, result.interpolation, result.t_s, result.depth_m, result.pitch_rad,
                      list(result.warnings), created=save.created)
    try:
        write_plan_file(save.folder, plan, pending=True)
    except OSError as exc:
        return replace(result, save_error=f"{save.folder}: {exc.strerror or exc}")
    return result


def parse_and_save(body: bytes, content_type: str, name: str, limits: Limits, save: PlanSave) -> PlanArrays | Refused:
    """:func:`~acrov_server.jobs.work.parse_plan`, then the plan saved (a worker process's job)."""
    return _saved(parse_plan(body, content_type, name, limits), save)


def scan_and_save(params: DamScanParams, limits: Limits, save: PlanSave) -> PlanArrays | Refused:
    """:func:`~acrov_server.jobs.work.scan_plan`, then the plan saved (a worker process's job)."""
    return _saved(scan_plan(params, limits), save)


# --- reading them back at start ----------------------------------------------------------------
def _document(path: Path) -> dict[str, Any]:
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise PlanFileError(f"{size / 1e6:.0f} MB, more than a plan file holds ({MAX_FILE_BYTES / 1e6:.0f} MB)")
    try:
        data: Any = json.loads(path.read_bytes())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlanFileError(f"not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise PlanFileError("not a JSON object")
    return data


def _created(data: dict[str, Any], path: Path) -> float:
    created = data.get("created")
    if created is None:
        return path.stat().st_mtime  # a file written by hand: its time
    if isinstance(created, bool) or not isinstance(created, (int, float)) or not math.isfinite(created):
        raise PlanFileError(f"created: {created!r} is not a time (Unix seconds)")
    return float(created)


def read_plan_file(path: Path, limits: Limits) -> StoredPlan:
    """The plan in ``path``, checked as an upload is; raises :class:`PlanFileError` (or OSError) saying why not."""
    plan_id = path.stem
    if not _ID.fullmatch(plan_id) or plan_id == SCENARIO_TRAJECTORY_ID:
        raise PlanFileError("the file name is no plan id (letters, digits, '_' and '-', not 'scenario')")
    data = _document(path)
    if data.get("id", plan_id) != plan_id:
        raise PlanFileError(f"id: {data.get('id')!r} is not the file's name {plan_id!r}")
    try:
        trajectory = Trajectory.model_validate(data.get("trajectory"))
    except ValidationError as exc:
        raise PlanFileError("trajectory: " + "; ".join(describe_validation_error(exc))) from None
    checked = check_plan(trajectory, limits)
    if isinstance(checked, Refused):
        raise PlanFileError("no longer feasible: " + "; ".join(checked.problems))
    return StoredPlan(plan_id, checked.name, checked.interpolation, checked.t_s, checked.depth_m, checked.pitch_rad,
                      list(checked.warnings), created=_created(data, path))


def load_plan_files(folder: Path, limits: Limits) -> LoadedPlans:
    """Every ``*.json`` plan of ``folder`` that passes :func:`read_plan_file`, oldest first; the rest skipped.

    Called at start, when no worker can be writing: the pending and temporary files there are
    the leftovers of uploads that never reached the store (or of a killed write), and are deleted.
    """
    loaded = LoadedPlans()
    if not folder.is_dir():
        return loaded
    for path in sorted([*folder.glob(".*.json.pending"), *folder.glob(".*.json.tmp")]):
        try:
            path.unlink()
            loaded.discarded.append(path.name)
        except OSError as exc:
            loaded.skipped.append(f"{path.name}: not deleted ({exc.strerror or exc})")
    for path in sorted(folder.glob("*.json")):
        try:
            loaded.plans.append(read_plan_file(path, limits))
        except (PlanFileError, OSError) as exc:
            loaded.skipped.append(f"{path.name}: {exc}")
        except Exception as exc:  # noqa: BLE001 - whatever a damaged file provokes, the server starts
            loaded.skipped.append(f"{path.name}: {type(exc).__name__}: {exc}")
    loaded.plans.sort(key=lambda plan: (plan.created, plan.id))
    return loaded


def recheck_plan_files(folder: Path, limits: Limits, *, skipped: list[str], unloaded: list[str]) -> PlanFilesRecheck:
    """The files the start skipped (``"NAME.json: why"``) and left unloaded (ids), looked at again.

    A skipped file deleted by the pilot is dropped, one fixed by hand is loadable; an unloaded
    plan whose file is gone is dropped. So the ``trajectory_files`` alert can clear once the
    pilot has done what it says.
    """
    out = PlanFilesRecheck()
    for line in skipped:
        name = line.split(":", 1)[0]
        path = folder / name
        if not path.is_file():
            continue
        try:
            out.loadable.append(read_plan_file(path, limits))
        except (PlanFileError, OSError) as exc:
            out.skipped.append(f"{name}: {exc}")
        except Exception as exc:  # noqa: BLE001 - as at start: a damaged file is skipped, never fatal
            out.skipped.append(f"{name}: {type(exc).__name__}: {exc}")
    out.unloaded = [plan_id for plan_id in unloaded if plan_file(folder, plan_id).is_file()]
    return out
