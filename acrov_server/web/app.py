"""The FastAPI app factory: routers, access rules, error handlers, the console's files, the lifespan."""

from __future__ import annotations

import asyncio
import re
from contextlib import asynccontextmanager
from typing import Any, AsyncIterator

from fastapi import FastAPI, Request
from fastapi.openapi.utils import get_openapi
from fastapi.responses import HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel
from pydantic.json_schema import models_json_schema

from .access import AccessMiddleware
from .admission import AdmissionMiddleware
from .errors import install_handlers
from .routes import api_router, ws_router
from .routes.controller import GAIN_EDIT_PATHS
from .runtime import Runtime
from .schemas import gains_schemas
from acrov_server.settings import Settings
from acrov_server.control.telemetry_frame import TelemetryFrame

__all__ = ["create_app", "add_wire_models", "WIRE_MODELS"]

#: What the server sends outside REST answers, published in the document's components all the same
#: (OpenAPI has no WebSocket operations): the console's generated declarations type the frame it reads
#: on /ws/telemetry from ``components.schemas.TelemetryFrame``, whatever the routes return.
WIRE_MODELS: tuple[type[BaseModel], ...] = (TelemetryFrame,)

_NO_CONSOLE = """<!doctype html><title>AC-ROV</title><p>The console's files are not installed here
(looked in {path}). The API is at <a href="/docs">/docs</a>.</p>"""

_DESCRIPTION = ("Modes, setpoints, trajectories and live gains of the AC-ROV over REST; telemetry on the WebSocket "
                "/ws/telemetry. SI units. Writes need `Authorization: Bearer <token>`; while a pilot lease is held, "
                "also its `X-Lease` (e-stop never does). Every error body is `{detail, code}` with a stable code. "
                "Bodies are strict JSON with a size limit per endpoint (`x-body-limit-bytes`). Each WebSocket message is "
                "a `TelemetryFrame` (see the schemas).")


def create_app(settings: Settings | None = None) -> FastAPI:
    """The operator server for one vehicle; the control loop runs while the app is up."""
    settings = settings or Settings.load()
    runtime = Runtime(settings)  # built here so a bad scenario/controller fails before the socket opens

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        await runtime.start()
        try:
            yield
        finally:
            await runtime.stop()

    app = FastAPI(title="AC-ROV operator server", version="0.2.0", lifespan=lifespan, description=_DESCRIPTION)
    app.state.runtime = runtime
    app.state.settings = settings
    install_handlers(app)
    app.include_router(api_router)
    app.include_router(ws_router)
    _wrong_methods(app)  # before the console's files: their mount matches every path
    _mount_console(app, settings)
    app.add_middleware(AccessMiddleware, settings=settings, refused=runtime.access_refused)
    app.add_middleware(AdmissionMiddleware, admission=runtime.admission, token=settings.token)  # outermost
    app.openapi = lambda: _openapi(app, runtime)  # type: ignore[method-assign]
    return app


def _openapi(app: FastAPI, runtime: Runtime) -> dict[str, Any]:
    """The OpenAPI document, with this vehicle's setpoint limits in ``SetpointIn`` (as its validation has them)."""
    if app.openapi_schema is None:
        schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
        env = runtime.envelope
        props = schema["components"]["schemas"]["SetpointIn"]["properties"]
        props["depth_m"] = {"type": "number", "minimum": env.depth_min_m, "maximum": env.depth_max_m,
                            "description": props["depth_m"].get("description", "")}
        pitch = env.max_pitch_rad
        props["pitch_rad"] = {"type": "number", "minimum": -pitch, "maximum": pitch,
                              "description": props["pitch_rad"].get("description", "")}
        add_wire_models(schema)
        gains_schemas(schema, patch_paths=GAIN_EDIT_PATHS, switch_component="ControllerSwitchIn")
        _reads_security(schema, reads_need_token=runtime.settings.reads_need_token)
        app.openapi_schema = schema
    return app.openapi_schema


def add_wire_models(schema: dict[str, Any]) -> None:
    """Put :data:`WIRE_MODELS` (and the models they use) into ``schema``'s components, as they serialise.

    A model a route already published is left as the route has it (the same model, same mode).
    """
    _, defs = models_json_schema([(m, "serialization") for m in WIRE_MODELS],
                                 ref_template="#/components/schemas/{model}")
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    for name, sub in defs.get("$defs", {}).items():
        components.setdefault(name, sub)


def _reads_security(schema: dict[str, Any], *, reads_need_token: bool) -> None:
    """The reads' security as enforced: optional on loop-back (or with --public-reads), else required with its 401.

    A read is an operation with the bearer scheme that documents no 401 (every write does).
    """
    for ops in schema["paths"].values():
        for op in ops.values():
            if not isinstance(op, dict) or "security" not in op or "401" in op.get("responses", {}):
                continue
            if reads_need_token:
                op["responses"]["401"] = {"description": "No Authorization: Bearer <pilot token> (reads need it "
                                                         "on a network bind)",
                                          "content": {"application/json": {"schema": {
                                              "$ref": "#/components/schemas/ErrorOut"}}}}
            else:
                op["security"] = [{}, *op["security"]]  # {}: no credentials needed


_ALL_METHODS = ["GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS", "TRACE"]


def _wrong_methods(app: FastAPI) -> None:
    """A method an API path does not take is 405 with that path's ``Allow`` (OPTIONS included), another path 404.

    Without this, the console's static mount at ``/`` (which matches every path) answered them:
    405 with ``Allow: GET, HEAD`` on a POST route, a wrong ``Allow`` for every client and schemathesis.
    """

    table: list[tuple[re.Pattern[str], frozenset[str], bool]] = []

    def methods_of(path: str) -> list[str]:
        if not table:  # from the OpenAPI document: what every client is told each path takes
            for template, ops in app.openapi()["paths"].items():
                parts = re.split(r"(\{[^}]+\})", template)  # odd items: the path's parameters
                pattern = re.compile("".join("[^/]+" if i % 2 else re.escape(part) for i, part in enumerate(parts)))
                methods = {m.upper() for m in ops}
                table.append((pattern, frozenset(methods | ({"HEAD"} if "GET" in methods else set())), len(parts) == 1))
        # A path the document names as it is (/api/trajectories/stop) takes its own methods, not also
        # those of a template it happens to match (/api/trajectories/{trajectory_id}).
        literal = [methods for pattern, methods, fixed in table if fixed and pattern.fullmatch(path)]
        if literal:
            return sorted(literal[0])
        return sorted({m for pattern, methods, _ in table if pattern.fullmatch(path) for m in methods})

    async def not_this_method(request: Request) -> JSONResponse:
        path = request.url.path
        # The first call builds the OpenAPI document (seconds of pure Python under load): not on the web's loop.
        allowed = methods_of(path) if table else await asyncio.to_thread(methods_of, path)
        if not allowed:
            return JSONResponse(status_code=404, content={"detail": f"no API endpoint {path}", "code": "not_found"})
        return JSONResponse(status_code=405, headers={"Allow": ", ".join(allowed)},
                            content={"detail": f"{request.method} is not allowed on {path}: {', '.join(allowed)}",
                                     "code": "method_not_allowed"})

    app.add_api_route("/api/{rest:path}", not_this_method, methods=_ALL_METHODS, include_in_schema=False)


def _mount_console(app: FastAPI, settings: Settings) -> None:
    folder = settings.frontend_dir
    if (folder / "index.html").exists():
        app.mount("/", StaticFiles(directory=folder, html=True), name="console")  # after the API: it matches all
        return

    @app.get("/", include_in_schema=False)
    def no_console() -> HTMLResponse:
        return HTMLResponse(_NO_CONSOLE.format(path=folder))
