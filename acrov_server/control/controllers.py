"""Controllers on the server: the per-axis mixer, the gains per controller, good gains, profiles.

Gain edits are validated in a worker process (:func:`acrov_server.jobs.work.check_gains`), never on
the control loop.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Mapping

from pydantic import BaseModel, ValidationError

from acrov_core.controllers.axis_mixer import AxisMixer
from acrov_core.controllers.base import Controller, ControllerContext
from acrov_core.controllers.registry import CONTROLLERS, make_controller
from acrov_core.errors import describe_errors

__all__ = ["AxisMixer", "ControllerBank", "schema_of"]

log = logging.getLogger("acrov.server")


class ControllerBank:
    """The controllers' gains (one set per controller), the good gains and the saved profile.

    Gains "held" when they flew ``hold_s`` of vehicle time without a flight alert; revert goes
    back to the last such set of the active controller.
    """

    def __init__(self, context: ControllerContext, *, hold_s: float, profile_path: Path | None,
                 vehicle_gains: Mapping[str, Mapping[str, Any]] | None = None) -> None:
        self.context = context
        # The vehicle's default gains (the plant file's [gains.<controller>]): what "defaults" means here.
        self.vehicle_gains = {k: dict(v) for k, v in (vehicle_gains or {}).items()}
        self.hold_s = hold_s
        self.profile_path = profile_path
        self.gains: dict[str, dict[str, Any]] = {}
        self.good: dict[str, dict[str, Any]] = {}
        self._since_t_s = 0.0
        self.profile_controller: str | None = None
        self.profile_warnings: list[str] = []
        self._load_profile()

    # --- creation --------------------------------------------------------------------
    def make(self, name: str, gains: Mapping[str, Any] | None = None, *, defaults: bool = False) -> Controller[Any]:
        """A new controller with this bank's gains for ``name`` (or the defaults) and ``gains`` over them."""
        base = {**self.vehicle_gains.get(name, {}), **({} if defaults else self.gains.get(name, {}))}
        controller = make_controller(name, {**base, **dict(gains or {})}, context=self.context)
        return controller

    def adopt(self, controller: Controller[Any], t_s: float) -> None:
        """``controller`` is now active with its gains."""
        current = controller.gains.model_dump(mode="json")
        self.gains[controller.name] = current
        self.good.setdefault(controller.name, current)
        self._since_t_s = t_s

    def gains_changed(self, controller: Controller[Any], t_s: float) -> None:
        self.gains[controller.name] = controller.gains.model_dump(mode="json")
        self._since_t_s = t_s

    def tick(self, controller: Controller[Any], t_s: float, flight_alert: bool) -> None:
        """Once per period: restart the clock on an alert; promote gains that held long enough."""
        if flight_alert:
            self._since_t_s = t_s
        elif t_s - self._since_t_s >= self.hold_s:
            self.good[controller.name] = self.gains.get(controller.name) or controller.gains.model_dump(mode="json")

    def last_good(self, name: str) -> dict[str, Any] | None:
        return self.good.get(name)

    # --- profile ---------------------------------------------------------------------
    def save_profile(self, active: str, gains: Mapping[str, Mapping[str, Any]]) -> Path:
        """Write ``gains`` (per controller) with ``active`` as the profile loaded at the next start."""
        if self.profile_path is None:
            raise OSError("no profile folder configured")
        self.profile_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.profile_path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"controller": active, "gains": dict(gains)}, indent=2, allow_nan=False) + "\n")
        tmp.replace(self.profile_path)  # atomic: a crash never leaves half a profile
        return self.profile_path

    def _load_profile(self) -> None:
        path = self.profile_path
        if path is None or not path.exists():
            return
        try:
            data = json.loads(path.read_text())
            gains = data.get("gains", {})
            controller = data.get("controller")
        except (OSError, ValueError, AttributeError) as exc:
            self.profile_warnings.append(f"{path}: ignored, not a readable profile ({exc})")
            return
        for name, values in gains.items() if isinstance(gains, dict) else []:
            if name not in CONTROLLERS:
                self.profile_warnings.append(f"{path}: unknown controller {name!r} ignored")
                continue
            try:
                self.gains[name] = CONTROLLERS[name].Gains.model_validate(values).model_dump(mode="json")
            except ValidationError as exc:
                self.profile_warnings.append(f"{path}: gains of {name!r} ignored: {'; '.join(describe_errors(exc))}")
        if isinstance(controller, str) and controller in CONTROLLERS:
            self.profile_controller = controller
        for warning in self.profile_warnings:
            log.warning(warning)


def schema_of(cls: type[Controller[Any]]) -> dict[str, Any]:
    gains: type[BaseModel] = cls.Gains
    return gains.model_json_schema()
