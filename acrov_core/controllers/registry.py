"""Controllers by name: the one place the CLI, the scenarios and the server look them up."""

from __future__ import annotations

from typing import Any, Mapping

from pydantic import BaseModel

from ..errors import UserError
from .base import Controller, ControllerContext
from .pid import PIDController

__all__ = ["CONTROLLERS", "controller_names", "controller_class", "make_controller"]

CONTROLLERS: dict[str, type[Controller]] = {PIDController.name: PIDController}


def _register_optional() -> None:
    """Adaptive controllers register here (imported lazily to keep the import graph one-way)."""
    try:
        from . import adaptive_registry  # noqa: F401  (adds to CONTROLLERS)
    except ImportError:
        pass


_register_optional()


def controller_names() -> list[str]:
    return list(CONTROLLERS)


def controller_class(name: str) -> type[Controller]:
    """The class registered under ``name``; raises UserError listing the known names."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise UserError(f"unknown controller {name!r}: choose one of {', '.join(CONTROLLERS)}") from None


def make_controller(name: str, gains: BaseModel | Mapping[str, Any] | None = None, *,
                    context: ControllerContext | None = None) -> Controller:
    """A new controller ``name`` with (partial) ``gains`` over its defaults."""
    return controller_class(name)(gains, context=context)
