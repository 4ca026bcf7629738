"""A live server on loopback in a background thread (tests, examples, benchmarks).

The port is chosen by the OS (``port=0``); leaving the context stops uvicorn, the control loop
and the scene, and joins the thread, so the port and the thread are released.

The hardware link's tests and benchmark run ``acrov emulate`` and ``acrov serve --backend
hardware`` as subprocesses (:func:`spawn_emulator`, :func:`spawn_hardware_server`).
"""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import uvicorn

from acrov_server.web.app import create_app
from acrov_server.web.net import bind_socket, uvicorn_config
from acrov_server.web.runtime import Runtime
from .settings import Settings

__all__ = ["LiveServer", "port_is_free", "udp_port_is_free", "Spawned", "EmulatorProcess", "HardwareServer",
           "ArdusubEmulator", "spawn_emulator", "spawn_ardusub_emulator", "spawn_hardware_server", "spawn_server"]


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


def udp_port_is_free(port: int, host: str = "127.0.0.1") -> bool:
    """Whether UDP ``port`` can be bound on ``host`` now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def port_is_free(port: int, host: str = "127.0.0.1") -> bool:
    """Whether ``port`` can be bound on ``host`` now (tests check that a stopped server released it).

    With ``SO_REUSEADDR``, as a server binds: a connection the server closed (its keep-alive
    timeout) leaves the port in TIME_WAIT for a minute, which is no listener holding it.
    """
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


# --- the hardware link in subprocesses: ``acrov emulate`` and ``acrov serve --backend hardware`` ---------
def _acrov_command() -> list[str]:
    return [sys.executable, "-m", "acrov_server.cli"]


@dataclass
class Spawned:
    """A subprocess of ours with its log; :meth:`stop` sends SIGTERM (then SIGKILL after ``timeout_s``)."""

    proc: subprocess.Popen[bytes]
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def stop(self, timeout_s: float = 15.0) -> int:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        return self.proc.returncode

    def kill(self) -> None:
        """SIGKILL: no clean-up at all (a crashed or frozen PC)."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=5)


@dataclass
class EmulatorProcess(Spawned):
    """A running ``acrov emulate --json``: its serial device, power-stage port and control API."""

    serial: str = ""
    thrust_udp: int = 0
    control: str = ""


@dataclass
class HardwareServer(Spawned):
    """A running ``acrov serve --backend hardware`` on an emulator."""

    url: str = ""


def _wait_for_line(sp: Spawned, pattern: str, timeout_s: float, what: str) -> "re.Match[str]":
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        match = re.search(pattern, sp.log())
        if match:
            return match
        if sp.proc.poll() is not None:
            raise RuntimeError(f"{what} exited with {sp.proc.returncode}:\n{sp.log()}")
        time.sleep(0.05)
    sp.stop()
    raise RuntimeError(f"{what} did not start within {timeout_s:g} s:\n{sp.log()}")


def spawn_emulator(folder: Path, *args: str, timeout_s: float = 60.0) -> EmulatorProcess:
    """``acrov emulate --json ARGS`` in a subprocess; returns once its line is printed (the API listens)."""
    log_path = folder / "emulate.log"
    with log_path.open("wb") as log:
        proc = subprocess.Popen([*_acrov_command(), "emulate", "--json", *args], stdout=log,
                                stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    emu = EmulatorProcess(proc, log_path)
    line = _wait_for_line(emu, r"\{\"serial\".*\}", timeout_s, "acrov emulate")
    info = json.loads(line.group(0))
    emu.serial, emu.thrust_udp, emu.control = info["serial"], info["thrust_udp"], info["control"]
    return emu


@dataclass
class ArdusubEmulator(Spawned):
    """A running ``acrov emulate --protocol ardusub --json``: the URL ``acrov serve --vehicle`` takes, its control API."""

    vehicle: str = ""
    control: str = ""


def spawn_ardusub_emulator(folder: Path, *args: str, timeout_s: float = 60.0) -> ArdusubEmulator:
    """``acrov emulate --protocol ardusub --json ARGS`` in a subprocess; returns once its line is printed."""
    log_path = folder / "emulate-ardusub.log"
    with log_path.open("wb") as log:
        proc = subprocess.Popen([*_acrov_command(), "emulate", "--protocol", "ardusub", "--json", *args], stdout=log,
                                stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    emu = ArdusubEmulator(proc, log_path)
    info = json.loads(_wait_for_line(emu, r"\{\"vehicle\".*\}", timeout_s, "acrov emulate").group(0))
    emu.vehicle, emu.control = info["vehicle"], info["control"]
    return emu


def spawn_hardware_server(folder: Path, emulator: EmulatorProcess, *args: str, token: str,
                          timeout_s: float = 60.0, env: dict[str, str] | None = None) -> HardwareServer:
    """``acrov serve --backend hardware`` on ``emulator``'s link (free port, no 3D scene); returns once it answers.

    ``env`` adds settings (``ACROV_...``) to the server's environment.
    """
    log_path = folder / "serve.log"
    cmd = [*_acrov_command(), "serve", "--backend", "hardware", "--serial", emulator.serial, "--thrusters",
           f"udp://127.0.0.1:{emulator.thrust_udp}", "--port", "0", "--viser-port", "0", "--runs",
           str(folder / "runs"), *args]
    with log_path.open("wb") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                env={**os.environ, **(env or {}), "ACROV_TOKEN": token, "PYTHONUNBUFFERED": "1"})
    server = HardwareServer(proc, log_path)
    server.url = _wait_for_line(server, r"console:\s+(http://[^/]+)/", timeout_s, "acrov serve").group(1)
    return server


def spawn_server(folder: Path, *args: str, token: str, timeout_s: float = 60.0,
                 env: dict[str, str] | None = None) -> HardwareServer:
    """``acrov serve ARGS`` (the simulator by default) in a subprocess on a free port, no 3D scene, recordings
    under ``folder/runs``; returns once its console line is printed (it answers)."""
    log_path = folder / "serve.log"
    cmd = [*_acrov_command(), "serve", "--port", "0", "--viser-port", "0", "--runs", str(folder / "runs"), *args]
    with log_path.open("wb") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                env={**os.environ, **(env or {}), "ACROV_TOKEN": token, "PYTHONUNBUFFERED": "1"})
    server = HardwareServer(proc, log_path)
    server.url = _wait_for_line(server, r"console:\s+(http://[^/]+)/", timeout_s, "acrov serve").group(1)
    return server
