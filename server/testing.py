"""A live server on loopback in a background thread (tests, examples, benchmarks).

The port is chosen by the OS (``port=0``); leaving the context stops uvicorn, the control loop
and the scene, and joins the thread, so the port and the thread are released.
"""

from __future__ import annotations

import socket
import threading
import time
from types import TracebackType

import uvicorn

from .app import create_app
from .net import bind_socket, uvicorn_config
from .runtime import Runtime
from .settings import Settings

__all__ = ["LiveServer", "port_is_free"]


class LiveServer:
    def __init__(self, settings: Settings, *, startup_timeout_s: float = 20.0) -> None:
        self.settings = settings
        self.app = create_app(settings)
        self.server = uvicorn.Server(uvicorn_config(self.app, settings))
        self.socket = bind_socket(settings.host, settings.port, sndbuf_bytes=settings.socket_sndbuf_bytes)
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.socket]},
                                       name="acrov-live-server", daemon=True)
        self.timeout = startup_timeout_s
        self.port = 0

    @property
    def runtime(self) -> Runtime:
        runtime: Runtime = self.app.state.runtime
        return runtime

    @property
    def url(self) -> str:
        return f"http://{self.settings.host}:{self.port}"

    def start(self) -> "LiveServer":
        self.thread.start()
        deadline = time.monotonic() + self.timeout
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the live server did not start")
            time.sleep(0.01)
        self.port = self.server.servers[0].sockets[0].getsockname()[1]
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=15.0)
        self.socket.close()
        if self.thread.is_alive():
            raise RuntimeError("the live server did not stop within 15 s")

    def __enter__(self) -> "LiveServer":
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()


def port_is_free(port: int, host: str = "127.0.0.1") -> bool:
    """Whether ``port`` can be bound on ``host`` now (tests check that a stopped server released it)."""
    with socket.socket() as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True
