"""The FastAPI app factory: routers, error handlers, the console's static files, the vehicle's lifespan."""

from __future__ import annotations

from contextlib import asynccontextmanager
from typing import AsyncIterator

from fastapi import FastAPI
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

from .errors import install_handlers
from .routes import api_router, ws_router
from .runtime import Runtime
from .settings import Settings

__all__ = ["create_app"]

_NO_CONSOLE = """<!doctype html><title>AC-ROV</title><p>The console's files are not installed here
(looked in {path}). The API is at <a href="/docs">/docs</a>.</p>"""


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

    app = FastAPI(title="AC-ROV operator server", version="0.1.0", lifespan=lifespan,
                  description="Modes, setpoints, trajectories and live gains of the AC-ROV over REST; telemetry "
                              "on the WebSocket /ws/telemetry. SI units. Writes need `Authorization: Bearer "
                              "<token>`; while a pilot lease is held, also its `X-Lease` (e-stop never does).")
    app.state.runtime = runtime
    app.state.settings = settings
    install_handlers(app)
    app.include_router(api_router)
    app.include_router(ws_router)
    _mount_console(app, settings)
    return app


def _mount_console(app: FastAPI, settings: Settings) -> None:
    folder = settings.frontend_dir
    if (folder / "index.html").exists():
        app.mount("/", StaticFiles(directory=folder, html=True), name="console")  # after the API: it matches all
        return

    @app.get("/", include_in_schema=False)
    def no_console() -> HTMLResponse:
        return HTMLResponse(_NO_CONSOLE.format(path=folder))
