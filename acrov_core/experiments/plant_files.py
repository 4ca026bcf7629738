"""Plant files: the simulated vehicle's physics as data (``acrov_core/data/scenarios/plants/*.toml``, the data folder's).

A plant file holds the parameters of the physics, under the names of the parameter models:
``[vehicle]`` (:class:`~acrov_core.plant.vehicle.VehicleParams`), ``[thrusters]``
(:class:`~acrov_core.plant.thrusters.ThrusterParams`, ``[thrusters.yoerger]`` for eq. 3.14),
``[sensors]`` (:class:`~acrov_core.sensing.sensors.SensorParams`) and ``[environment]``
(:class:`~acrov_core.plant.environment.EnvironmentParams`); a missing key keeps the model's
default (App. E's value). An optional ``[ranges]`` table gives a documented physical range
per parameter, by the same dotted names::

    [ranges]
    vehicle.damping_heave_nspm = { low = 0.1, high = 3.0, basis = "Table 8.1: 0.2 from free-diving trials" }
    thrusters.dead_zone_n = [0.0, 0.5]

A value outside its range is an error, so a fitted plant (the later calibration) stays
inside them: :meth:`PlantSpec.with_values` changes values by name, range-checked, and
:meth:`PlantSpec.to_toml` writes the file back. ``appendix-e`` (today's defaults) and
``pool`` (pre-calibration estimates of the vehicle in the pool, ``docs/pool-plant.md``) ship.

A bad file raises :class:`~acrov_core.errors.UserError` with one line naming the file, the
key and what is allowed (the CLI exits 2).
"""

from __future__ import annotations

import difflib
import math
import os
from enum import Enum
from pathlib import Path
from typing import Any, Mapping

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from acrov_core.plant.environment import EnvironmentParams
from acrov_core.errors import UserError, describe_error, error_message
from .data_folders import plant_dirs
from .toml_files import dotted_keys, read_toml
from acrov_core.sensing.sensors import SensorParams
from acrov_core.closed_loop.simulation import SimConfig
from acrov_core.plant.thrusters import ThrusterParams
from acrov_core.plant.vehicle import VehicleParams

__all__ = [
    "SECTIONS",
    "DEFAULT_PLANT",
    "ParameterRange",
    "PlantSpec",
    "plant_names",
    "plant_path",
    "load_plant",
    "merge_physics",
    "gains_problem",
]

#: The physics sections of a plant file (and of a scenario), with their models.
SECTIONS: dict[str, type[BaseModel]] = {
    "vehicle": VehicleParams,
    "thrusters": ThrusterParams,
    "sensors": SensorParams,
    "environment": EnvironmentParams,
}

#: The thruster keys a plant file's ``[[thrusters.units]]`` set (written as units, not as keys).
_GEOMETRY_KEYS = ("l1_m", "l2_m", "horizontal_mount_z_m", "vertical_mount_z_m", "limit_n")

#: The plant of a scenario that names none: App. E's vehicle (the models' defaults).
DEFAULT_PLANT = "appendix-e"


class ParameterRange(BaseModel):
    """A parameter's documented physical range, inclusive; ``[low, high]`` in a file is short for it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    low: float = Field(allow_inf_nan=False, description="Smallest physical value (the parameter's unit)")
    high: float = Field(allow_inf_nan=False, description="Largest physical value (the parameter's unit)")
    basis: str = Field("", max_length=500, description="Why this range (source, estimate)")

    @model_validator(mode="before")
    @classmethod
    def _from_pair(cls, data: Any) -> Any:
        if isinstance(data, (list, tuple)):
            if len(data) != 2:
                raise ValueError(f"a range is [low, high], got {len(data)} numbers")
            return {"low": data[0], "high": data[1]}
        return data

    @model_validator(mode="after")
    def _ordered(self) -> "ParameterRange":
        if self.low > self.high:
            raise ValueError(f"low {self.low:g} is above high {self.high:g}")
        return self

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high


def _is_range(table: Mapping[str, Any]) -> bool:
    """A range's own table (``low`` / ``high``), not a section of ranges."""
    return "low" in table or "high" in table


class PlantSpec(BaseModel):
    """A plant: the physics of one simulated vehicle, and the documented ranges of its parameters."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, max_length=64, description="Short name (the file's stem)")
    description: str = Field("", max_length=4000)
    vehicle: VehicleParams = VehicleParams()
    thrusters: ThrusterParams = ThrusterParams()
    sensors: SensorParams = SensorParams()
    environment: EnvironmentParams = EnvironmentParams()
    ranges: dict[str, ParameterRange] = Field(
        default_factory=dict, description="Dotted parameter name (section.field) -> its physical range")
    gains: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="[gains.<controller>]: the vehicle's default gains of each controller "
                                          "(partial, over the controller's own defaults)")

    @model_validator(mode="after")
    def _known_gains(self) -> "PlantSpec":
        problem = gains_problem(self.gains)
        if problem:
            raise ValueError(problem)
        return self

    @model_validator(mode="before")
    @classmethod
    def _flatten_ranges(cls, data: Any) -> Any:
        if isinstance(data, Mapping) and isinstance(data.get("ranges"), Mapping):
            return {**data, "ranges": dotted_keys(data["ranges"], is_leaf=_is_range)}
        return data

    @model_validator(mode="after")
    def _inside_ranges(self) -> "PlantSpec":
        problems = [p for key, rng in self.ranges.items() if (p := self._range_problem(key, rng))]
        if problems:
            raise ValueError("; ".join(problems))
        return self

    def _range_problem(self, key: str, rng: ParameterRange) -> str | None:
        try:
            value = self.value(key)
        except KeyError as exc:
            return f"ranges.{key}: {exc.args[0]}"
        values = value if isinstance(value, tuple) else (value,)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            return f"ranges.{key}: {key} is not a number"
        outside = [v for v in values if not rng.contains(float(v))]
        if outside:
            shown = value if isinstance(value, tuple) else f"{value:g}"
            return f"{key} = {shown} is outside its range [{rng.low:g}, {rng.high:g}]"
        return None

    # --- parameters by name ------------------------------------------------------------
    def value(self, key: str) -> Any:
        """The parameter ``section.field`` (or ``thrusters.yoerger.field``).

        Raises
        ------
        KeyError
            With a message naming what is allowed.
        """
        parts = key.split(".")
        if parts[0] not in SECTIONS:
            raise KeyError(f"unknown section {parts[0]!r}: one of {', '.join(SECTIONS)}")
        obj: Any = getattr(self, parts[0])
        for i, part in enumerate(parts[1:], start=1):
            fields = type(obj).model_fields if isinstance(obj, BaseModel) else {}
            if part not in fields:
                where = ".".join(parts[:i])
                raise KeyError(f"no parameter {part!r} in [{where}]{_suggestion(part, list(fields))}")
            obj = getattr(obj, part)
        if isinstance(obj, BaseModel):
            raise KeyError(f"{key} is a table, not a parameter")
        return obj

    def with_values(self, values: Mapping[str, Any]) -> "PlantSpec":
        """A validated copy with parameters changed by dotted name (ranges checked).

        Raises
        ------
        KeyError
            An unknown name. ``pydantic.ValidationError``: a value its model refuses or outside its range.
        """
        data = self.file_data()
        for key, new in values.items():
            self.value(key)  # KeyError for an unknown name
            *path, leaf = key.split(".")
            node = data
            for part in path:
                node = node.setdefault(part, {})
            node[leaf] = new
        return PlantSpec.model_validate(data)

    @property
    def parameter_names(self) -> list[str]:
        """Every numeric parameter's dotted name (what ranges and :meth:`with_values` take)."""
        names: list[str] = []
        for section in SECTIONS:
            names += _numeric_fields(getattr(self, section), section)
        return names

    # --- what it builds ------------------------------------------------------------------
    def config(self, *, plant_dt_s: float | None = None) -> SimConfig:
        """The :class:`~acrov_core.closed_loop.simulation.SimConfig` of this plant (the RK4 step: SimConfig's default)."""
        extra = {} if plant_dt_s is None else {"plant_dt_s": plant_dt_s}
        return SimConfig(vehicle=self.vehicle, thrusters=self.thrusters, sensors=self.sensors,
                         environment=self.environment, **extra)

    def physics(self) -> dict[str, dict[str, Any]]:
        """Each section's parameters as plain data (what a scenario's overrides merge into)."""
        return {section: _model_data(getattr(self, section)) for section in SECTIONS}

    def file_data(self) -> dict[str, Any]:
        """Everything as the plain data of a plant file (``to_toml``'s input)."""
        data: dict[str, Any] = {"name": self.name, "description": self.description, **self.physics()}
        if self.ranges:
            data["ranges"] = {k: r.model_dump() for k, r in self.ranges.items()}
        if self.gains:
            data["gains"] = {k: dict(v) for k, v in self.gains.items()}
        return data

    def to_toml(self) -> str:
        """This plant as a plant file (every parameter written; ranges as inline tables)."""
        data = self.file_data()
        # The thrusters as units (the AC-ROV's six too): their geometry replaces the legacy keys it sets.
        thrusters = {k: v for k, v in data["thrusters"].items() if k not in ("units", *_GEOMETRY_KEYS)}
        thrusters["units"] = [_model_data(u) for u in self.thrusters.geometry_units]
        data["thrusters"] = thrusters
        lines = [f"name = {_toml_value(data['name'])}", f"description = {_toml_value(data['description'])}"]
        for section in SECTIONS:
            lines += _toml_table(section, data[section])
        for controller, values in self.gains.items():
            lines += _toml_table(f"gains.{controller}", values)
        if self.ranges:
            lines += ["", "[ranges]"]
            for key, rng in data["ranges"].items():
                lines.append(f"{key} = {{ low = {_toml_value(rng['low'])}, high = {_toml_value(rng['high'])}, "
                             f"basis = {_toml_value(rng['basis'])} }}")
        return "\n".join(lines) + "\n"


def gains_problem(gains: Mapping[str, Any]) -> str | None:
    """What is wrong with a ``[gains.<controller>]`` table (an unknown controller or gain, a refused value), or None."""
    from acrov_core.controllers.registry import CONTROLLERS

    for name, values in gains.items():
        if name not in CONTROLLERS:
            return f"gains.{name}: unknown controller (one of {', '.join(CONTROLLERS)})"
        if not isinstance(values, Mapping):
            return f"gains.{name}: a table of gains"
        model = CONTROLLERS[name].Gains
        try:
            model.model_validate({**model().model_dump(), **values})
        except ValidationError as exc:
            return f"gains.{name}.{_one_line(exc)}"
    return None


def _model_data(model: BaseModel) -> dict[str, Any]:
    """A model's fields (not its computed ones) as plain data, enums as their values."""
    return model.model_dump(mode="json", exclude=set(type(model).model_computed_fields))


def _numeric_fields(model: BaseModel, prefix: str) -> list[str]:
    names: list[str] = []
    for name in type(model).model_fields:
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            names += _numeric_fields(value, f"{prefix}.{name}")
        elif isinstance(value, float) or (isinstance(value, tuple) and value and isinstance(value[0], float)):
            names.append(f"{prefix}.{name}")
    return names


def _suggestion(word: str, allowed: list[str]) -> str:
    close = difflib.get_close_matches(word, allowed, n=1, cutoff=0.6)
    if close:
        return f" (did you mean {close[0]!r}?)"
    return f" (allowed: {', '.join(allowed)})" if allowed else ""


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, Enum):
        value = value.value
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError("a plant file holds finite numbers only")
        return repr(value)
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        return f'"{escaped}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _toml_inline(table: Mapping[str, Any]) -> str:
    return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in table.items() if v is not None) + " }"


def _toml_table(name: str, table: Mapping[str, Any], *, header: str | None = None) -> list[str]:
    """A table's lines (None values left out: the model's default); nested tables and arrays of tables after."""
    lines = ["", header or f"[{name}]"]
    nested = []
    arrays = []
    for key, value in table.items():
        if value is None:
            continue
        if isinstance(value, Mapping):
            nested.append((key, value))
        elif isinstance(value, (list, tuple)) and value and all(isinstance(v, Mapping) for v in value):
            arrays.append((key, value))
        else:
            lines.append(f"{key} = {_toml_value(value)}")
    for key, value in nested:
        lines += _toml_table(f"{name}.{key}", value)
    for key, rows in arrays:
        for row in rows:
            lines += ["", f"[[{name}.{key}]]"]
            lines += [f"{k} = {_toml_inline(v) if isinstance(v, Mapping) else _toml_value(v)}"
                      for k, v in row.items() if v is not None]
    return lines


def merge_physics(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``overrides`` over ``base``, nested tables merged key by key (neither is changed)."""
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge_physics(out[key], value)
        else:
            out[key] = value
    return out


# --- finding and loading -------------------------------------------------------------------
def plant_names() -> list[str]:
    """The plants that can be named (every ``*.toml`` of :func:`plant_dirs`)."""
    return sorted({p.stem for d in plant_dirs() for p in d.glob("*.toml")})


def _plant_path(name_or_path: str | Path, base_dir: str | Path | None) -> Path:
    text = str(name_or_path)
    if text.endswith(".toml") or "/" in text or os.sep in text:
        path = Path(text)
        return path if path.is_absolute() or base_dir is None else Path(base_dir) / path
    for folder in plant_dirs():
        candidate = folder / f"{text}.toml"
        if candidate.exists():
            return candidate
    raise UserError(f"unknown plant {text!r}: choose one of {', '.join(plant_names())} or give a path to a .toml file")


def plant_path(name_or_path: str | Path, base_dir: str | Path | None = None) -> Path:
    """The file a plant name or path refers to (what :func:`load_plant` reads).

    Raises
    ------
    UserError
        An unknown plant name.
    """
    return _plant_path(name_or_path, base_dir)


def _one_line(exc: ValidationError) -> str:
    """The problems of a plant file on one line, unknown keys with what is allowed."""
    out = []
    for err in exc.errors():
        loc = err.get("loc", ())
        if not loc:
            out.append(error_message(err))
            continue
        text = describe_error(err)
        if err.get("type") == "extra_forbidden":
            model: Any = PlantSpec
            for part in loc[:-1]:
                field = model.model_fields.get(part) if isinstance(part, str) else None
                model = field.annotation if field is not None else None
                if not (isinstance(model, type) and issubclass(model, BaseModel)):
                    break
            if isinstance(model, type) and issubclass(model, BaseModel):
                text += _suggestion(str(loc[-1]), list(model.model_fields))
        out.append(text)
    return "; ".join(out)


def load_plant(name_or_path: str | Path, *, base_dir: str | Path | None = None) -> PlantSpec:
    """Load and validate a plant by name (``NAME.toml`` of :func:`~acrov_core.experiments.data_folders.plant_dirs`) or path.

    Parameters
    ----------
    name_or_path : str or Path
        A plant name (see :func:`plant_names`) or a path to a ``.toml`` file.
    base_dir : str or Path, optional
        The folder a relative path is relative to (a scenario's), else the working directory.

    Raises
    ------
    UserError
        Unknown name, unreadable or malformed TOML, an unknown key, a value its model
        refuses or outside its range: one line naming the file, the key and what is allowed.
    """
    path = _plant_path(name_or_path, base_dir)
    data = read_toml(path, what="plant file")
    data.setdefault("name", path.stem)
    try:
        return PlantSpec.model_validate(data)
    except ValidationError as exc:
        raise UserError(f"{path}: {_one_line(exc)}") from None
