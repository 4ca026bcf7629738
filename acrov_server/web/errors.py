"""User mistakes as HTTP answers with a stable ``code``: never a 500, never a traceback.

Every error body is ``{"detail": ..., "code": "..."}``: ``detail`` is the message (for 422 a
list of ``{loc, msg, type}``, each message naming the field and the rule), ``code`` one of
:data:`CODES`, stable across releases so that clients can act on it. FastAPI's default
validation handler echoes the input, which fails to serialise when it is NaN; ours never
echoes it.
"""

from __future__ import annotations

import logging
from typing import Any, Final, Mapping, TypeGuard, get_args

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException

from acrov_core.errors import UserError, error_location, error_message

from acrov_server.control.lease import LeaseConflict
from acrov_server.control.refusals import ErrorCode, GainRefused, InputError, PrearmRefused, Refusal
from acrov_server.backends import NotSupported
from acrov_server.control.modes import ModeConflict, ModeRequestError

__all__ = ["install_handlers", "problem", "error_body", "CODES", "is_error_code"]

log = logging.getLogger("acrov.server")

#: The HTTP status of each code.
CODES: Final[Mapping[ErrorCode, int]] = {
    "invalid_input": 422, "gains_refused": 422, "infeasible": 422,
    "unauthorized": 401, "host_not_allowed": 400, "not_found": 404, "method_not_allowed": 405,
    "request_timeout": 408, "body_too_large": 413, "busy": 503,
    "conflict": 409, "estop_latched": 409, "not_armed": 409, "input_not_neutral": 409, "trajectory_running": 409,
    "surfacing": 409, "no_trajectory": 409, "lease_required": 409, "lease_mismatch": 409, "lease_held": 409,
    "no_lease": 409, "gains_changed": 409, "no_good_gains": 409, "other_controller": 409, "not_supported": 409,
    "sensor_link_lost": 409, "depth_sensor_failed": 409, "prearm_failed": 409,
    "vehicle_refuses_arming": 409,
}
# mypy checks that every key is a code; this, at import, that every code has a status.
if set(CODES) != set(get_args(ErrorCode)):
    raise RuntimeError(f"errors.CODES and ErrorCode differ: {sorted(set(CODES) ^ set(get_args(ErrorCode)))}")


def is_error_code(code: object) -> TypeGuard[ErrorCode]:
    """True when ``code`` is one of :data:`ErrorCode` (the domain exceptions carry theirs as ``str``)."""
    return isinstance(code, str) and code in CODES


def error_body(code: ErrorCode, detail: Any, **extra: Any) -> dict[str, Any]:
    return {"detail": detail, "code": code, **extra}


def problem(loc: tuple[str | int, ...], msg: str, kind: str = "value_error") -> dict[str, Any]:
    return {"loc": list(loc), "msg": msg, "type": kind}


def _clean(err: Mapping[str, Any]) -> dict[str, Any]:
    """A pydantic error without its input and context (they may hold NaN or bytes)."""
    loc = [x if isinstance(x, (str, int)) else str(x) for x in err.get("loc", ())]
    # The field without where it came from ("body", "query"), unless that is all there is.
    field = error_location([x for x in loc[1:] if x != "body"], default=error_location(loc))
    return {"loc": loc, "msg": f"{field}: {error_message(err)}", "type": str(err.get("type", "value_error"))}


def _unprocessable(details: list[dict[str, Any]], code: ErrorCode = "invalid_input", **extra: Any) -> JSONResponse:
    return JSONResponse(status_code=422, content=error_body(code, details, **extra))


_HTTP_CODES: dict[int, ErrorCode] = {401: "unauthorized", 404: "not_found", 405: "method_not_allowed", 413: "body_too_large",
               408: "request_timeout", 503: "busy", 400: "invalid_input"}


def install_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _request_validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        return _unprocessable([_clean(e) for e in exc.errors()])

    @app.exception_handler(ValidationError)
    async def _model_validation(_: Request, exc: ValidationError) -> JSONResponse:
        return _unprocessable([_clean({**e, "loc": ("body", *e.get("loc", ()))}) for e in exc.errors()])

    @app.exception_handler(InputError)
    async def _input(_: Request, exc: InputError) -> JSONResponse:
        return _unprocessable([problem(("body", *exc.loc), p) for p in exc.problems])

    @app.exception_handler(ModeRequestError)
    async def _mode_request(_: Request, exc: ModeRequestError) -> JSONResponse:
        return _unprocessable([problem(("body", exc.field), f"{exc.field}: {exc}")])

    @app.exception_handler(GainRefused)
    async def _gains(_: Request, exc: GainRefused) -> JSONResponse:
        return _unprocessable([problem(("body", "gains"), e) for e in exc.errors], "gains_refused",
                              warnings=exc.warnings)

    @app.exception_handler(UserError)
    async def _user(_: Request, exc: UserError) -> JSONResponse:
        problems = getattr(exc, "problems", None) or [str(exc)]
        return _unprocessable([problem(("body",), p) for p in problems], "infeasible")

    @app.exception_handler(Refusal)
    async def _refused(_: Request, exc: Refusal) -> JSONResponse:
        headers = None if exc.retry_after_s is None else {"Retry-After": str(exc.retry_after_s)}
        extra = {"checks": exc.checks} if isinstance(exc, PrearmRefused) else {}
        return JSONResponse(status_code=CODES[exc.code], content=error_body(exc.code, str(exc), **extra),
                            headers=headers)

    async def _coded_conflict(_: Request, exc: Exception) -> JSONResponse:
        code = getattr(exc, "code", None)
        return JSONResponse(status_code=409, content=error_body(code if is_error_code(code) else "conflict", str(exc)))

    for cls in (ModeConflict, LeaseConflict, NotSupported):
        app.add_exception_handler(cls, _coded_conflict)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        code: ErrorCode = _HTTP_CODES.get(exc.status_code, "invalid_input" if exc.status_code < 500 else "busy")
        return JSONResponse(status_code=exc.status_code, content=error_body(code, exc.detail),
                            headers=getattr(exc, "headers", None))
