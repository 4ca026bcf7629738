"""A campaign's spec file: controllers, base scenario, uncertain parameters, sampling, metrics.

A spec is TOML (``docs/campaigns.md`` has a sample, ``campaigns/`` ships one)::

    name = "heave-damping"
    scenario = "nominal"            # a scenario name or .toml path
    plant = "pool"                  # optional: replaces the scenario's plant
    controllers = ["pid", "l1"]     # optional: every registered controller
    duration_s = 60.0               # optional: the scenario's

    [sampling]
    method = "lhs"                  # or "sobol" (scipy.stats.qmc, scrambled), or "saltelli"
    samples = 100                   # saltelli: N base samples (a power of two), N (d + 2) design points
    seed = 1

    [parameters]
    vehicle.damping_heave_nspm = { distribution = "uniform", low = 0.05, high = 3.0, source = "Table 8.1" }
    vehicle.floatability_n = { distribution = "normal", mean = -1.2, std = 0.15, low = -1.5, high = -0.9, source = "ch. 7.3.2" }
    impacts.force_scale = { distribution = "uniform", low = 0.5, high = 1.5, source = "ch. 8.2" }

A parameter is a plant-file key (``section.field``, ``thrusters.yoerger.field``); a number
given to a per-thruster list (``thrusters.forward_gain``) sets every thruster's (six, eight, ...). The base scenario's
impacts have keys of their own (:data:`IMPACT_KEYS`), each applied to every impact of the
scenario: ``impacts.force_scale`` multiplies each force, ``impacts.duration_s`` sets each
pulse's length (the force kept, so the impulse changes with it), ``impacts.lever_arm_x_m``
sets the forward component of each point of application. Each sample of the
design is checked against the parameter models when the spec loads (its bounds, or the
distribution's 1e-9 quantiles, about 6 standard deviations, where unbounded), so a campaign never fails mid-way
on a value the model refuses. A bad spec raises :class:`~acrov_core.errors.UserError`: one
line naming the file and the field.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Literal, Mapping

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from acrov_core.plant.environment import Impact
from ..errors import UserError, format_validation_error
from .parameters import Parameter, Sampling
from .sampling import extremes
from acrov_core.experiments.plant_files import SECTIONS
from acrov_core.experiments.scenarios import Scenario, load_scenario
from acrov_core.experiments.toml_files import dotted_keys, read_toml

__all__ = ["CampaignSpec", "load_spec", "apply_values", "METRIC_NAMES", "IMPACT_KEYS",
           "base_scenario"]

#: The Table 8.3 metrics a row can keep, by their names in ``acrov run --json`` (dotted).
#: Each impact of the base scenario adds ``impact<i>.<field>`` columns (:func:`metric_columns`).
METRIC_NAMES: tuple[str, ...] = (
    "depth.settling_time_s", "depth.ss_max_error_m", "depth.ss_rmse_m", "depth.error_at_15s_m",
    "pitch.settling_time_s", "pitch.ss_max_error_rad", "pitch.ss_rmse_rad", "rms_force_n", "input_noise_n",
)
#: Per impact: the recovery metrics of Table 8.3.
IMPACT_FIELDS: tuple[str, ...] = ("recovery_time_s", "max_overshoot_m", "pitch_recovery_time_s",
                                  "pitch_max_overshoot_rad")
#: The keys of the scenario's impacts (``impacts.<key>``), each applied to every impact; what each does.
IMPACT_KEYS: dict[str, str] = {
    "force_scale": "multiplies every impact's force_n (dimensionless)",
    "duration_s": "sets every impact's duration_s [s] (the force kept: the impulse scales with it)",
    "lever_arm_x_m": "sets the forward (x, body frame) component of every impact's lever_arm_m [m]",
}


class CampaignSpec(BaseModel):
    """A validated campaign spec (module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, max_length=64)
    description: str = Field("", max_length=4000)
    scenario: str = Field(min_length=1, max_length=1000, description="Base scenario: a name or a .toml path")
    plant: str | None = Field(None, min_length=1, max_length=1000, description="Replaces the scenario's plant")
    controllers: list[str] | None = Field(None, min_length=1)
    duration_s: float | None = Field(None, gt=0, le=7200, allow_inf_nan=False)
    sampling: Sampling
    parameters: dict[str, Parameter] = Field(min_length=1)
    metrics: list[str] = Field(default_factory=lambda: list(METRIC_NAMES), min_length=1,
                               description="Table 8.3 metrics to keep (surfaced and saturation always are)")
    base_dir: str | None = Field(None, exclude=True)

    @model_validator(mode="before")
    @classmethod
    def _flatten_parameters(cls, data: Any) -> Any:
        if isinstance(data, Mapping) and isinstance(data.get("parameters"), Mapping):
            return {**data, "parameters": dotted_keys(data["parameters"], is_leaf=_is_parameter)}
        return data

    @model_validator(mode="after")
    def _known_metrics(self) -> "CampaignSpec":
        unknown = [m for m in self.metrics if m not in METRIC_NAMES]
        if unknown:
            raise ValueError(f"metrics: unknown {', '.join(map(repr, unknown))}: choose from {', '.join(METRIC_NAMES)}")
        return self

    def controller_names(self) -> list[str]:
        from ..controllers.registry import controller_names

        return list(self.controllers) if self.controllers is not None else list(controller_names())

    def fingerprint(self) -> str:
        """A digest of everything that decides the rows (a results folder belongs to one campaign)."""
        data = self.model_dump(mode="json", exclude={"description"})
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def _is_parameter(table: Mapping[str, Any]) -> bool:
    """A parameter's own table (it names its ``distribution``), not a section of parameters."""
    return "distribution" in table


def base_scenario(spec: CampaignSpec) -> Scenario:
    """The scenario every run starts from (the spec's plant and duration applied)."""
    path = spec.scenario
    if path.endswith(".toml") and spec.base_dir and not Path(path).is_absolute():
        path = str(Path(spec.base_dir) / path)
    plant = spec.plant
    if plant is not None and plant.endswith(".toml") and spec.base_dir and not Path(plant).is_absolute():
        plant = str(Path(spec.base_dir) / plant)
    sc = load_scenario(path, plant=plant)
    return sc if spec.duration_s is None else sc.model_copy(update={"duration_s": spec.duration_s})


def _apply_impacts(scenario: Scenario, values: Mapping[str, float]) -> list[Impact]:
    """The scenario's impacts with the ``impacts.*`` keys of ``values`` applied (each to every impact)."""
    if not scenario.impacts:
        raise KeyError(f"the scenario has no impacts for {', '.join(values)} to vary")
    impacts = [imp.model_dump() for imp in scenario.impacts]
    for key, value in values.items():
        name = key.split(".", 1)[1] if "." in key else ""
        if name not in IMPACT_KEYS:
            raise KeyError(f"no impact key {name!r}: one of {', '.join('impacts.' + k for k in IMPACT_KEYS)}")
        for imp in impacts:
            if name == "force_scale":
                imp["force_n"] = imp["force_n"] * value
            elif name == "duration_s":
                imp["duration_s"] = value
            else:
                imp["lever_arm_m"] = (value, *imp["lever_arm_m"][1:])
    return [Impact.model_validate(imp) for imp in impacts]


def apply_values(scenario: Scenario, values: Mapping[str, float]) -> Scenario:
    """``scenario`` with plant parameters and impact keys set by dotted name (validated by their models).

    Raises
    ------
    KeyError
        An unknown name (the message says what is allowed).
    pydantic.ValidationError
        A value its model refuses.
    """
    data: dict[str, dict[str, Any]] = {}
    impact_values = {k: v for k, v in values.items() if k.split(".", 1)[0] == "impacts"}
    for key, value in values.items():
        section, *path = key.split(".")
        if section == "impacts":
            continue
        if section not in SECTIONS:
            raise KeyError(f"unknown section {section!r}: one of {', '.join(SECTIONS)}, or impacts")
        if not path:
            raise KeyError(f"{key} is a table, not a parameter")
        model = getattr(scenario, section)
        # Fields only: the computed ones (weight_n, ...) are not inputs.
        node: dict[str, Any] = data.setdefault(section, model.model_dump(exclude=set(type(model).model_computed_fields)))
        for part in path[:-1]:
            if not isinstance(node.get(part), dict):
                raise KeyError(f"no table {part!r} in [{section}]")
            node = node[part]
        leaf = path[-1]
        if leaf not in node or isinstance(node[leaf], dict):
            raise KeyError(f"no parameter {leaf!r} in [{'.'.join([section, *path[:-1]])}]")
        old = node[leaf]
        if isinstance(old, bool) or not isinstance(old, (int, float, tuple, list)):
            raise KeyError(f"{key} is not a number")
        node[leaf] = [value] * len(old) if isinstance(old, (tuple, list)) else value
    update: dict[str, Any] = {section: SECTIONS[section].model_validate(d) for section, d in data.items()}
    if impact_values:
        update["impacts"] = _apply_impacts(scenario, impact_values)
    return scenario.model_copy(update=update)


def _check_parameters(spec: CampaignSpec, scenario: Scenario, source: str) -> None:
    """Each parameter's extreme values against the base scenario's models (one line on failure)."""
    for key, param in spec.parameters.items():
        for value in extremes(param):
            try:
                apply_values(scenario, {key: value})
            except KeyError as exc:
                raise UserError(f"{source}: parameters.{key}: {exc.args[0]}") from None
            except ValidationError as exc:
                raise UserError(f"{source}: parameters.{key} = {value:g}: "
                                f"{format_validation_error(exc)} (narrow its bounds)") from None


def load_spec(path: str | Path, *, plant: str | None = None) -> CampaignSpec:
    """Load and check a campaign spec: the fields, the controllers, the scenario, every parameter.

    ``path`` is a ``.toml`` file, or the name of one in the data folder's ``campaigns/`` or of a
    shipped one (``thesis-uncertainty``, ``thesis-sobol``, ``bluerov2-uncertainty``). ``plant``
    (a name or a ``.toml`` path) replaces the spec's and the scenario's plant (``acrov campaign
    run --plant``); the parameters are checked against it.

    Raises
    ------
    UserError
        One line naming the file and the field that is wrong, and what is allowed.
    """
    from ..controllers.registry import controller_class
    from ..experiments.data_folders import SHIPPED_CAMPAIGNS, user_data_dir

    p = Path(path)
    if p.suffix != ".toml":  # a name: the data folder's campaigns/, then the shipped ones
        found = [d / f"{p}.toml" for d in (user_data_dir() / "campaigns", SHIPPED_CAMPAIGNS)]
        p = next((f for f in found if f.is_file()), found[-1])
    data = read_toml(p)
    data.setdefault("name", p.stem)
    data["base_dir"] = str(p.parent)
    if plant is not None:
        data["plant"] = str(Path(plant).resolve()) if plant.endswith(".toml") else plant
    try:
        spec = CampaignSpec.model_validate(data)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, source=str(p))) from None
    for c in spec.controller_names():
        try:
            controller_class(c)
        except UserError as exc:
            raise UserError(f"{p}: controllers: {exc}") from None
    try:
        scenario = base_scenario(spec)
    except UserError as exc:
        raise UserError(f"{p}: scenario: {exc}") from None
    _check_parameters(spec, scenario, str(p))
    return spec
