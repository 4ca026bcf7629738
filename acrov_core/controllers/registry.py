"""Controllers by name: the one place the CLI, the scenarios, the comparison and the server look them up.

Every controller module is imported here directly, so an error in any of them fails the
import of the registry (and of everything that uses it) at once rather than leaving a
shorter list. The order of :data:`CONTROLLERS` is the order of ``acrov compare``'s tables
and figures and of the console's selector: the thesis' four in its order, then ours.
"""

from __future__ import annotations

from typing import Any, Mapping, TypeVar

from pydantic import BaseModel

from ..errors import UserError
from .base import Controller, ControllerContext
from .l1 import L1Controller
from .l1_extended import L1ExtNPController, L1ExtPIDController, L1ExtSatController
from .nasf import NASFController
from .pid import PIDController

__all__ = ["CONTROLLERS", "BUILT_IN", "controller_names", "controller_class", "make_controller", "register",
           "unregister"]

#: The controllers shipped with the package, in registry order.
BUILT_IN: tuple[type[Controller[Any]], ...] = (
    PIDController,
    NASFController,
    L1Controller,
    L1ExtPIDController,
    L1ExtNPController,
    L1ExtSatController,
)

#: Name to class of every registered controller, in registry order.
CONTROLLERS: dict[str, type[Controller[Any]]] = {cls.name: cls for cls in BUILT_IN}

C = TypeVar("C", bound=type[Controller[Any]])


def register(cls: C) -> C:
    """Add a controller class under its ``name``, after those registered so far (a decorator too).

    Parameters
    ----------
    cls : type of Controller
        A concrete subclass with a ``name`` and a pydantic ``Gains`` model.

    Returns
    -------
    type of Controller
        ``cls`` itself.

    Raises
    ------
    TypeError
        If ``cls`` is not a concrete controller with a name and a gains model.
    ValueError
        If another class is registered under that name.
    """
    if not (isinstance(cls, type) and issubclass(cls, Controller)) or getattr(cls, "__abstractmethods__", None):
        raise TypeError(f"{cls!r} is not a concrete Controller subclass")
    name = getattr(cls, "name", None)
    gains = getattr(cls, "Gains", None)
    if not (isinstance(name, str) and name):
        raise TypeError(f"{cls.__name__} has no name")
    if not (isinstance(gains, type) and issubclass(gains, BaseModel)):
        raise TypeError(f"{cls.__name__}.Gains is not a pydantic model")
    known = CONTROLLERS.get(name)
    if known is not None and known is not cls:
        raise ValueError(f"controller name {name!r} is taken by {known.__module__}.{known.__qualname__}")
    CONTROLLERS[name] = cls
    return cls


def unregister(name: str) -> type[Controller[Any]]:
    """Remove a controller added with :func:`register` and return its class (built-ins stay).

    Raises
    ------
    KeyError
        If nothing is registered under ``name``.
    ValueError
        If ``name`` is a built-in controller's.
    """
    cls = CONTROLLERS[name]
    if cls in BUILT_IN:
        raise ValueError(f"{name!r} is a built-in controller")
    return CONTROLLERS.pop(name)


def controller_names() -> list[str]:
    """The registered controllers' names, in registry order."""
    return list(CONTROLLERS)


def controller_class(name: str) -> type[Controller[Any]]:
    """The class registered under ``name``; raises UserError listing the known names."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise UserError(f"unknown controller {name!r}: choose one of {', '.join(CONTROLLERS)}") from None


def make_controller(name: str, gains: BaseModel | Mapping[str, Any] | None = None, *,
                    context: ControllerContext | None = None) -> Controller[Any]:
    """A new controller ``name`` with (partial) ``gains`` over its defaults."""
    return controller_class(name)(gains, context=context)
