"""The parameter map: every gain of every controller, and the failsafe settings, as MAVLink parameters.

A MAVLink parameter has a name of at most 16 characters and a float value with a type tag.
A gain's name is its controller's prefix and the field's name in capitals
(``PID_DEPTH_KP``); a name longer than 16 characters loses its unit suffix, then, if still
too long, has its words abbreviated (:data:`WORDS`). docs/mavlink.md lists every name
(:func:`markdown_table` writes that table; a test checks the two agree).

Types: a float gain is ``REAL32`` (its value rounded to 7 significant digits when set, the
precision of a float32); an integer ``INT32``; a bool ``UINT8`` 0/1; a choice (``Literal``)
``UINT8``, the index of the choice in the list given in the docs; a tuple of bools ``UINT8``, a
bit mask (bit i is element i). The failsafe settings are read-only here (they are the
server's settings: ``ACROV_FS_...`` at start).
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass
from typing import Any, Callable, Literal

from acrov_core.controllers.registry import CONTROLLERS

from ..settings import PREARM_CHECKS, Settings
from .arming import ARMING_CHECKS, arming_check_value, default_prearm

__all__ = ["ParamSpec", "ParamError", "PREFIXES", "WORDS", "gain_specs", "failsafe_specs", "prearm_specs", "vehicle_specs",
           "param_name",
           "find_owner", "markdown_table", "REAL32", "INT32", "UINT8"]

#: MAV_PARAM_TYPE values.
UINT8, INT32, REAL32 = 1, 6, 9
MAX_NAME = 16

#: Each controller's name prefix.
PREFIXES = {"pid": "PID", "nasf": "NASF", "l1": "L1", "l1_ext_pid": "L1P", "l1_ext_np": "L1N", "l1_ext_sat": "L1S"}
_UNITS = {"n", "nm", "s", "m", "rad", "kg", "kgm2", "nspm", "nmsprad", "mps"}
#: Words abbreviated in names that are still too long without their unit.
WORDS = {"depth": "D", "pitch": "P", "integral": "I", "limit": "LIM", "derivative": "DER", "filter": "FLT",
         "delta": "DL", "frac": "FR", "priority": "PRI", "adaptation": "ADAPT", "substeps": "SUBST",
         "reserve": "RSV", "margin": "MRG", "full": "FL", "rate": "RT", "feedforward": "FF",
         "tolerance": "TOL", "estimate": "EST"}


class ParamError(ValueError):
    """A value that this parameter cannot take (the message says which values it can)."""


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One parameter: its name, where its value lives and how it is encoded."""

    name: str
    field: str  # the gain's field, or the setting's name
    mav_type: int
    kind: Literal["float", "int", "bool", "choice", "mask"]
    choices: tuple[str, ...] = ()
    bits: int = 0
    read_only: bool = False
    unit: str = ""
    #: A read-only parameter that is no setting: its value, and why it cannot be set.
    value: Callable[[], float] | None = None
    why_read_only: str = ""

    def encode(self, value: Any) -> float:
        """The parameter's float value for the field's value."""
        if self.kind == "choice":
            return float(self.choices.index(value)) if value in self.choices else -1.0
        if self.kind == "mask":
            return float(sum(1 << i for i, on in enumerate(value) if on))
        if self.kind == "bool":
            return 1.0 if value else 0.0
        return float(value)

    def decode(self, value: float) -> Any:
        """The field's value for a PARAM_SET value; raises ParamError saying what is allowed."""
        if not math.isfinite(value):
            raise ParamError(f"{self.name}: {value} is not a finite number")
        if self.kind == "float":
            return float(f"{value:.7g}")  # a float32 carries 7 digits: 4.89 comes as 4.8899998
        if value != round(value):
            raise ParamError(f"{self.name}: {value:g} is not a whole number ({self._allowed()})")
        whole = int(round(value))
        if self.kind == "int":
            return whole
        if self.kind == "bool":
            if whole not in (0, 1):
                raise ParamError(f"{self.name}: {whole} is neither 0 nor 1")
            return bool(whole)
        if self.kind == "choice":
            if not 0 <= whole < len(self.choices):
                raise ParamError(f"{self.name}: {whole} is not one of {self._allowed()}")
            return self.choices[whole]
        if not 0 <= whole < (1 << self.bits):
            raise ParamError(f"{self.name}: {whole} is not a {self.bits}-bit mask (0 to {(1 << self.bits) - 1})")
        return [bool(whole >> i & 1) for i in range(self.bits)]

    def _allowed(self) -> str:
        if self.kind == "choice":
            return ", ".join(f"{i} {c}" for i, c in enumerate(self.choices))
        return "an integer"


def param_name(prefix: str, field: str) -> str:
    """The parameter name of ``field`` under ``prefix`` (at most 16 characters; see the module docstring)."""
    words = field.split("_")
    for candidate in (words, _without_unit(words), [WORDS.get(w, w) for w in _without_unit(words)]):
        name = "_".join([prefix, *candidate]).upper()
        if len(name) <= MAX_NAME:
            return name
    raise ValueError(f"no parameter name of at most {MAX_NAME} characters for {prefix} {field!r}: add its words "
                     "to acrov_server.mavlink.params.WORDS")


def _without_unit(words: list[str]) -> list[str]:
    out = list(words)
    while len(out) > 1 and out[-1] in _UNITS:
        out.pop()
    return out


def _spec(name: str, field: str, annotation: Any, *, read_only: bool = False) -> ParamSpec:
    origin = typing.get_origin(annotation)
    if origin is Literal:
        choices = tuple(str(c) for c in typing.get_args(annotation))
        return ParamSpec(name, field, UINT8, "choice", choices=choices, read_only=read_only)
    if origin is tuple:
        return ParamSpec(name, field, UINT8, "mask", bits=len(typing.get_args(annotation)), read_only=read_only)
    if annotation is bool:
        return ParamSpec(name, field, UINT8, "bool", read_only=read_only)
    if annotation is int:
        return ParamSpec(name, field, INT32, "int", read_only=read_only)
    return ParamSpec(name, field, REAL32, "float", read_only=read_only)


def gain_specs(controller: str) -> list[ParamSpec]:
    """The parameters of ``controller``'s gains, in the gains model's order."""
    prefix = PREFIXES.get(controller, controller.upper()[:6])
    fields = CONTROLLERS[controller].Gains.model_fields
    return [_spec(param_name(prefix, field), field, info.annotation) for field, info in fields.items()]


#: The failsafe settings shown (read-only), with ArduSub's names where it has them.
_FAILSAFES = {"FS_PILOT_INPUT": "fs_pilot_input", "FS_PILOT_TIMEOUT": "fs_pilot_timeout_s",
              "FS_GCS_ENABLE": "fs_gcs_enable", "FS_GCS_TIMEOUT": "heartbeat_timeout_s",
              "FS_LEAK_ENABLE": "fs_leak_enable", "FS_DEPTH_ENABLE": "fs_depth_enable",
              "FS_DEPTH_STUCK": "fs_depth_stuck_s", "FS_SENSOR_TMO": "fs_sensor_timeout_s",
              "FS_LOCKUP": "fs_lockup_s", "FS_SATURATION": "fs_saturation_s",
              "FS_PWR_TMO": "fs_power_stage_timeout_s", "FS_STALE_INPUT": "stale_input_s"}


def failsafe_specs() -> list[ParamSpec]:
    fields = Settings.model_fields
    return [_spec(name, field, fields[field].annotation, read_only=True) for name, field in _FAILSAFES.items()]


#: The pre-dive checks' thresholds shown beside their settings (read-only, as the failsafes).
_PREARM_THRESHOLDS = ("prearm_link_window_s", "prearm_depth_tolerance_m", "prearm_level_rad", "prearm_still_radps")


def prearm_specs() -> list[ParamSpec]:
    """The pre-dive checks' settings (``PRE_<CHECK>``: 0 on, 1 warn, 2 off) and thresholds, read-only."""
    fields = Settings.model_fields
    names = [f"prearm_{check}" for check in PREARM_CHECKS] + list(_PREARM_THRESHOLDS)
    return [_spec(param_name("PRE", field.removeprefix("prearm_")), field, fields[field].annotation, read_only=True)
            for field in names]


def vehicle_specs(settings: Settings | None = None) -> list[ParamSpec]:
    """What the vehicle is, as ArduSub's parameters (read-only): ARMING_CHECK (:mod:`.arming`).

    Its value is the mask of the checks that refuse an arm with ``settings``' pre-dive checks
    (None: their defaults).
    """
    prearm = settings.prearm_settings() if settings is not None else default_prearm()
    checks = len(ARMING_CHECKS) + len(prearm)
    return [ParamSpec("ARMING_CHECK", "arming_check", INT32, "int", read_only=True,
                      value=lambda: float(arming_check_value(prearm=prearm)),
                      why_read_only=f"it is the mask of the {checks} arming checks set on: the pre-dive checks are "
                                    "the server's settings (prearm_<check>, PRE_* here; docs/mavlink.md)")]


def find_owner(name: str) -> str | None:
    """Which controller has a gain parameter called ``name`` (None: none has)."""
    for controller in CONTROLLERS:
        if any(spec.name == name for spec in gain_specs(controller)):
            return controller
    return None


def markdown_table() -> str:
    """The parameter names of docs/mavlink.md: one row per controller gain, then the failsafes."""
    rows = ["| parameter | controller | field | type |", "|---|---|---|---|"]
    for controller in CONTROLLERS:
        for spec in gain_specs(controller):
            rows.append(f"| `{spec.name}` | {controller} | `{spec.field}` | {_type_text(spec)} |")
    for spec in failsafe_specs():
        rows.append(f"| `{spec.name}` | (failsafe, read-only) | `{spec.field}` | {_type_text(spec)} |")
    for spec in prearm_specs():
        rows.append(f"| `{spec.name}` | (pre-dive check, read-only) | `{spec.field}` | {_type_text(spec)} |")
    for spec in vehicle_specs():
        rows.append(f"| `{spec.name}` | (vehicle, read-only) | `{spec.field}` | {_type_text(spec)} |")
    return "\n".join(rows)


def _type_text(spec: ParamSpec) -> str:
    if spec.kind == "choice":
        return "UINT8: " + ", ".join(f"{i} `{c}`" for i, c in enumerate(spec.choices))
    if spec.kind == "mask":
        return f"UINT8 bit mask of {spec.bits} bools"
    return {"float": "REAL32", "int": "INT32", "bool": "UINT8 0/1"}[spec.kind]


if __name__ == "__main__":  # python -m acrov_server.mavlink.params: the table of docs/mavlink.md
    print(markdown_table())
