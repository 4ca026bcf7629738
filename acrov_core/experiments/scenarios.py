"""Scenarios as data: the schema of ``scenarios/*.toml`` and their loading.

A scenario fixes the physics, the trajectory, the events and the duration. The physics is
a plant (``plant = "pool"``, a plant name (:func:`~acrov_core.experiments.data_folders.plant_dirs`) or a path to a plant file, see
:mod:`acrov_core.experiments.plant_files`; without the key, App. E's defaults, the ``appendix-e`` plant)
with the scenario's own ``[vehicle]``, ``[thrusters]``, ``[sensors]`` and ``[environment]``
keys over it (buoyancy's ``floatability_n = -1.4``). The command line's ``--plant`` replaces
the scenario's plant (:func:`load_scenario`'s ``plant``); the overrides still apply. A bad
file gets an error naming the file, the field and what is allowed, as a
:class:`~acrov_core.errors.UserError`.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from acrov_core.experiments.data_folders import scenario_dirs, scenario_path
from acrov_core.plant.environment import BuoyancyChange, EnvironmentParams, EventSchedule, Impact
from acrov_core.errors import UserError, format_validation_error
from .toml_files import read_toml
from .plant_files import DEFAULT_PLANT, SECTIONS, gains_problem, load_plant, merge_physics
from acrov_core.sensing.sensors import SensorParams
from acrov_core.closed_loop.simulation import SimConfig
from acrov_core.plant.thrusters import ThrusterParams
from acrov_core.trajectories import (
    DamScanParams,
    Trajectory,
    TrajectoryPoint,
    dam_scan,
    thesis_profile,
    trajectory_from_csv,
)
from acrov_core.plant.vehicle import VehicleParams

__all__ = ["TrajectorySpec", "Scenario", "scenario_names", "scenario_system", "load_scenario",
           "ACROV_SYSTEM", "ROLL_DISK_SYSTEM"]

#: The system of a scenario file without a ``system`` key: the AC-ROV, this module's :class:`Scenario`.
ACROV_SYSTEM = "ac-rov"
#: ``system = "roll-disk"``: App. A's four-thruster vehicle (:mod:`acrov_core.roll_disk`), not loaded here.
ROLL_DISK_SYSTEM = "roll-disk"


class TrajectorySpec(BaseModel):
    """Where a scenario's references come from: the thesis profile, points, a file or a dam scan."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["thesis", "points", "file", "dam_scan"] = Field(
        "thesis", description="'thesis' (ch. 8.2), inline 'points', a JSON/CSV 'file', or a 'dam_scan'"
    )
    points: list[TrajectoryPoint] | None = Field(None, description="With kind = 'points'")
    file: str | None = Field(None, description="With kind = 'file': path relative to the scenario file")
    dam_scan: DamScanParams | None = Field(None, description="With kind = 'dam_scan'")

    @model_validator(mode="after")
    def _matching_fields(self) -> "TrajectorySpec":
        needed = {"points": self.points, "file": self.file, "dam_scan": self.dam_scan}
        if self.kind in needed and needed[self.kind] is None:
            raise ValueError(f"kind = '{self.kind}' needs the field '{self.kind}'")
        return self


class Scenario(BaseModel):
    """One experiment: physics, trajectory, events and duration."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, max_length=64, description="Short name (the file's stem)")
    description: str = Field("", max_length=2000)
    duration_s: float = Field(180.0, gt=0, le=7200, allow_inf_nan=False, description="Run length [s]")
    seed: int = Field(1, ge=0, description="Sensor-noise seed")
    plant: str = Field(DEFAULT_PLANT, min_length=1, max_length=1000,
                       description="The plant: a plant name (the data folder's plants/, then the shipped ones) or a "
                                   "path to a plant file (relative to the scenario's folder); the sections below "
                                   "override its parameters")
    trajectory: TrajectorySpec = TrajectorySpec()
    vehicle: VehicleParams = VehicleParams()
    thrusters: ThrusterParams = ThrusterParams()
    sensors: SensorParams = SensorParams()
    environment: EnvironmentParams = EnvironmentParams()
    impacts: list[Impact] = Field(default_factory=list, description="Force pulses (earth frame)")
    buoyancy_changes: list[BuoyancyChange] = Field(default_factory=list)
    gains: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="[gains.<controller>]: the vehicle's default gains (the plant file's, "
                                          "the scenario's own over them); acrov run, compare and serve start there")
    base_dir: str | None = Field(None, exclude=True, description="Folder of the file (for relative paths)")

    @model_validator(mode="after")
    def _known_gains(self) -> "Scenario":
        problem = gains_problem(self.gains)
        if problem:
            raise ValueError(problem)
        return self

    @model_validator(mode="before")
    @classmethod
    def _on_plant(cls, data: Any) -> Any:
        """The sections are the named plant's parameters with the scenario's over them.

        Without a ``plant`` key the models' defaults are App. E's, which is the
        ``appendix-e`` plant (a test keeps the two equal), so nothing is read.
        """
        if not isinstance(data, dict) or not isinstance(data.get("plant"), str):
            return data
        plant = load_plant(data["plant"], base_dir=data.get("base_dir"))
        physics = plant.physics()
        merged: dict[str, Any] = {section: merge_physics(physics[section], data.get(section) or {})
                                  for section in SECTIONS if isinstance(data.get(section) or {}, dict)}
        if isinstance(data.get("gains") or {}, dict):
            merged["gains"] = merge_physics(plant.gains, data.get("gains") or {})
        return {**data, **merged}

    def config(self) -> SimConfig:
        return SimConfig(vehicle=self.vehicle, thrusters=self.thrusters, sensors=self.sensors,
                         environment=self.environment)

    def events(self) -> EventSchedule:
        """A fresh event schedule (events are consumed by a run)."""
        return EventSchedule(list(self.impacts), list(self.buoyancy_changes))

    def build_trajectory(self) -> Trajectory:
        spec = self.trajectory
        if spec.kind == "thesis":
            return thesis_profile()
        # TrajectorySpec's validator guarantees the field of its kind: the `or` never applies.
        if spec.kind == "points":
            return Trajectory(name=self.name, points=tuple(spec.points or ()))
        if spec.kind == "dam_scan":
            return dam_scan(spec.dam_scan)
        return _load_trajectory_file(Path(self.base_dir or ".") / (spec.file or ""))


def _load_trajectory_file(path: Path) -> Trajectory:
    try:
        text = path.read_text()
    except OSError as exc:
        raise UserError(f"{path}: cannot read trajectory file ({exc.strerror})") from None
    try:
        if path.suffix.lower() == ".csv":
            return trajectory_from_csv(text, name=path.stem)
        return Trajectory.model_validate_json(text)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, source=str(path))) from None
    except ValueError as exc:
        raise UserError(f"{path}: {exc}") from None


def scenario_system(path: Path) -> str | None:
    """The ``system`` a scenario file declares (:data:`ACROV_SYSTEM` without the key); None if unreadable."""
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    system = data.get("system", ACROV_SYSTEM)
    return system if isinstance(system, str) else None


def scenario_names(*, system: str = ACROV_SYSTEM) -> list[str]:
    """The shipped scenarios of one ``system`` (default: the AC-ROV's).

    A file that cannot be read counts as the AC-ROV's, so that loading it says what is wrong.
    """
    names = set()
    for p in (p for folder in scenario_dirs() for p in folder.glob("*.toml")):
        found = scenario_system(scenario_path(p.stem))  # a user's file shadows the shipped one
        if found == system or (found is None and system == ACROV_SYSTEM):
            names.add(p.stem)
    return sorted(names)


def load_scenario(name_or_path: str | Path, *, plant: str | Path | None = None) -> Scenario:
    """Load and validate a scenario by name (``scenarios/NAME.toml``) or path.

    Parameters
    ----------
    name_or_path : str or Path
        A scenario name (see :func:`scenario_names`) or a path to a ``.toml`` file.
    plant : str or Path, optional
        A plant name or plant file (relative to the working directory) that replaces the
        scenario's ``plant`` (the command line's ``--plant``); the scenario's own parameter
        overrides still apply over it.

    Raises
    ------
    UserError
        Unknown name, unreadable or malformed TOML, or a field that fails validation; the
        message names the file, the field and what is allowed. A bad plant: the plant
        file's message (see :func:`~acrov_core.experiments.plant_files.load_plant`).
    """
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = scenario_path(str(name_or_path))
        if not path.exists():
            raise UserError(f"unknown scenario {str(name_or_path)!r}: choose one of {', '.join(scenario_names())}"
                            " or give a path to a .toml file")
    data = read_toml(path)
    if data.get("system", ACROV_SYSTEM) != ACROV_SYSTEM:
        raise UserError(f"{path}: a {data['system']!r} scenario is not the AC-ROV's (no depth-pitch plant or "
                        f"controller): run it with `acrov run {path.stem}`")
    data.setdefault("name", path.stem)
    data["base_dir"] = str(path.parent)
    if plant is not None:
        data["plant"] = _plant_argument(plant)
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, source=str(path))) from None


def _plant_argument(plant: str | Path) -> str:
    """A ``--plant`` value: a name as it is, a path made absolute (it is relative to the working directory)."""
    text = str(plant)
    if text.endswith(".toml") or "/" in text or os.sep in text:
        return str(Path(text).resolve())
    return text
