"""Roll-disk scenarios as data: ``scenarios/roll-disk-*.toml`` (``system = "roll-disk"``).

A file names its system, its disk, which parts of the controller run, the gyroscopic
settings to run it with (scenario 4: both), the yaw oscillation and the duration; optional
``[vehicle]`` keys override :class:`~.config.RollDiskParams` (``[vehicle.hull]`` the hull's).
The AC-ROV's scenario list and loader leave these files out (:func:`~acrov_core.experiments.scenarios.scenario_names`);
a bad file gets one sentence naming the file, the field and what is allowed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..errors import UserError, format_validation_error
from acrov_core.experiments.toml_files import read_toml
from acrov_core.experiments.data_folders import scenario_path
from acrov_core.experiments.scenarios import ROLL_DISK_SYSTEM, scenario_names, scenario_system
from .config import DISK_INERTIAS_KGM2, DiskSize, RollDiskParams
from .controller import AttitudeReference, RollDiskControl

__all__ = ["YawOscillation", "RollDiskScenario", "roll_disk_scenario_names", "is_roll_disk_scenario",
           "load_roll_disk_scenario"]


class YawOscillation(BaseModel):
    """psi_des = -A cos(2 pi t / T) from psi = -A at rest (no step at the start); pitch held."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    amplitude_rad: float = Field(math.pi / 4, gt=0, le=math.pi / 2, allow_inf_nan=False,
                                 description="A: yaw between -A and +A [rad] (A.5.1: 45 deg)")
    period_s: float = Field(50.0 / 3.0, gt=0.5, le=3600, allow_inf_nan=False, description="T [s]")
    pitch_rad: float = Field(0.0, ge=-1.0, le=1.0, allow_inf_nan=False, description="Pitch held [rad] (A.5.1: 0)")

    def at(self, t_s: float) -> AttitudeReference:
        w = 2.0 * math.pi / self.period_s
        a = self.amplitude_rad
        return AttitudeReference(self.pitch_rad, 0.0, 0.0, -a * math.cos(w * t_s), a * w * math.sin(w * t_s),
                                 a * w * w * math.cos(w * t_s))


class RollDiskScenario(BaseModel):
    """One App. A.5 experiment: vehicle and disk, controller, gyroscopic settings, trajectory, duration."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    system: Literal["roll-disk"] = Field(description="Which vehicle: 'roll-disk' (App. A)")
    name: str = Field(min_length=1, max_length=64)
    description: str = Field("", max_length=2000)
    duration_s: float = Field(50.0, gt=0, le=3600, allow_inf_nan=False, description="Run length [s] (A.5: 50 s)")
    disk: DiskSize = Field("small", description="Table A.1's disk: 'small', 'medium' or 'big'")
    gyroscopic: list[bool] = Field([False], min_length=1, max_length=2,
                                   description="Run once per setting of the gyroscopic torques (A.5.4: [false, true])")
    plant_dt_s: float = Field(0.005, gt=0, le=0.01, allow_inf_nan=False, description="Plant step [s]")
    controller: RollDiskControl = RollDiskControl()
    trajectory: YawOscillation = YawOscillation()
    vehicle: dict[str, object] = Field(default_factory=dict,
                                       description="Overrides of the vehicle's parameters (RollDiskParams' fields)")

    @field_validator("gyroscopic")
    @classmethod
    def _distinct(cls, v: list[bool]) -> list[bool]:
        if len(set(v)) != len(v):
            raise ValueError("each gyroscopic setting at most once")
        return v

    def params(self, *, gyroscopic: bool, source: str | None = None) -> RollDiskParams:
        """The vehicle with this scenario's disk, overrides and gyroscopic setting.

        ``source`` names the file in the error about a bad override (a :class:`UserError`).
        """
        base = {"disk_inertia_kgm2": DISK_INERTIAS_KGM2[self.disk], **self.vehicle, "gyroscopic": gyroscopic}
        hull = self.vehicle.get("hull")
        if isinstance(hull, dict):  # over the default hull (neutral), not over App. E's floating one
            base["hull"] = {**RollDiskParams().hull.model_dump(exclude={"weight_n", "buoyancy_n"}), **hull}
        try:
            return RollDiskParams.model_validate(base)
        except ValidationError as exc:
            where = f"{source or 'scenario ' + repr(self.name)} [vehicle]"
            raise UserError(format_validation_error(exc, source=where)) from None


def roll_disk_scenario_names() -> list[str]:
    """The shipped roll-disk scenarios (``system = "roll-disk"`` in ``scenarios/``)."""
    return scenario_names(system=ROLL_DISK_SYSTEM)


def _path_of(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    return path if path.suffix == ".toml" else scenario_path(str(name_or_path))


def is_roll_disk_scenario(name_or_path: str | Path) -> bool:
    """True if this name or file is a roll-disk scenario (an unreadable one is not: its loader says why)."""
    return scenario_system(_path_of(name_or_path)) == ROLL_DISK_SYSTEM


def load_roll_disk_scenario(name_or_path: str | Path) -> RollDiskScenario:
    """Load and validate a roll-disk scenario by name (``scenarios/NAME.toml``) or path.

    Raises
    ------
    UserError
        Unknown name, unreadable or malformed TOML, a field that fails validation, or a
        file of another system; the message names the file and the field.
    """
    path = _path_of(name_or_path)
    if not path.exists():
        raise UserError(f"unknown roll-disk scenario {str(name_or_path)!r}: choose one of "
                        f"{', '.join(roll_disk_scenario_names())} or give a path to a .toml file")
    data = read_toml(path)
    data.setdefault("name", path.stem)
    try:
        scenario = RollDiskScenario.model_validate(data)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, source=str(path))) from None
    for setting in scenario.gyroscopic:  # the [vehicle] overrides are checked now, not at run time
        scenario.params(gyroscopic=setting, source=str(path))
    return scenario
