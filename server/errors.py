"""User mistakes as HTTP answers: 422 naming the field and the rule, 409 for the wrong state; never a 500.

FastAPI's default validation handler echoes the input, which fails to serialise when it is
NaN; ours never echoes it.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError

from acrov_core.errors import UserError

from .auth import LeaseConflict
from .backends import NotSupported
from .modes import ModeConflict, ModeRequestError

__all__ = ["InputError", "Conflict", "NotFound", "GainRefused", "install_handlers", "problem"]

log = logging.getLogger("acrov.server")


class InputError(ValueError):
    """HTTP 422 about one field."""

    def __init__(self, loc: tuple[str | int, ...], message: str) -> None:
        super().__init__(message)
        self.loc = loc


class Conflict(Exception):
    """HTTP 409: valid, but not now."""


class NotFound(Exception):
    """HTTP 404."""


class GainRefused(Exception):
    """HTTP 422: the gain change is unsafe or out of range; nothing changed."""

    def __init__(self, errors: list[str], warnings: list[str]) -> None:
        super().__init__("; ".join(errors))
        self.errors = errors
        self.warnings = warnings


def problem(loc: tuple[str | int, ...], msg: str, kind: str = "value_error") -> dict[str, Any]:
    return {"loc": list(loc), "msg": msg, "type": kind}


def _clean(err: dict[str, Any]) -> dict[str, Any]:
    """A pydantic error without its input and context (they may hold NaN or bytes)."""
    loc = [x if isinstance(x, (str, int)) else str(x) for x in err.get("loc", ())]
    field = ".".join(str(x) for x in loc[1:] if x != "body") or ".".join(str(x) for x in loc) or "(root)"
    msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")
    return {"loc": loc, "msg": f"{field}: {msg}", "type": str(err.get("type", "value_error"))}


def _unprocessable(details: list[dict[str, Any]], **extra: Any) -> JSONResponse:
    return JSONResponse(status_code=422, content={"detail": details, **extra})


def install_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _request_validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        return _unprocessable([_clean(e) for e in exc.errors()])

    @app.exception_handler(ValidationError)
    async def _model_validation(_: Request, exc: ValidationError) -> JSONResponse:
        return _unprocessable([_clean({**e, "loc": ("body", *e.get("loc", ()))}) for e in exc.errors()])

    @app.exception_handler(InputError)
    async def _input(_: Request, exc: InputError) -> JSONResponse:
        return _unprocessable([problem(("body", *exc.loc), str(exc))])

    @app.exception_handler(ModeRequestError)
    async def _mode_request(_: Request, exc: ModeRequestError) -> JSONResponse:
        return _unprocessable([problem(("body", exc.field), f"{exc.field}: {exc}")])

    @app.exception_handler(GainRefused)
    async def _gains(_: Request, exc: GainRefused) -> JSONResponse:
        return _unprocessable([problem(("body", "gains"), e) for e in exc.errors], warnings=exc.warnings)

    @app.exception_handler(UserError)
    async def _user(_: Request, exc: UserError) -> JSONResponse:
        problems = getattr(exc, "problems", None) or [str(exc)]
        return _unprocessable([problem(("body",), p) for p in problems])

    async def _conflict(_: Request, exc: Exception) -> JSONResponse:
        return JSONResponse(status_code=409, content={"detail": str(exc)})

    for cls in (Conflict, ModeConflict, LeaseConflict, NotSupported):
        app.add_exception_handler(cls, _conflict)

    @app.exception_handler(NotFound)
    async def _not_found(_: Request, exc: NotFound) -> JSONResponse:
        return JSONResponse(status_code=404, content={"detail": str(exc)})
