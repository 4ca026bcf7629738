"""Constants, statistics, budgets and tallies, and the server under test (started, stopped, measured)."""

from __future__ import annotations

import asyncio
import contextlib
import math
import os
import re
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx


__all__ = ['AUTH', 'BIG_POINTS', 'Budget', 'ESTOP_EVERY_S', 'HOST', 'MB', 'Server', 'SetupError', 'TARGET_ESTOP_E2E_MS', 'TARGET_GAP_MAX_MS', 'TARGET_GAP_P99_MS', 'TARGET_PERIODS_PCT', 'TARGET_RSS_GROWTH_MB', 'TOKEN', 'Tally', 'WARMUP_S', 'fmt', 'http_client', 'median', 'number', 'percentile', 'retry_after_s', 'start_server', 'stop_server', 'tree_rss_mb']

HOST = "127.0.0.1"  # loop-back only: nothing here ever talks to another address
TOKEN = "hostile-load-bench-token-0123"  # at least 16 characters
AUTH = {"Authorization": f"Bearer {TOKEN}"}

WARMUP_S = 2.0  # after arming and the upload, before the baseline RSS
ESTOP_EVERY_S = 5.0
BIG_POINTS = 100_000
MB = 1024 * 1024

# Targets: the loop keeps its period whatever the web does.
TARGET_PERIODS_PCT = 99.0
TARGET_GAP_P99_MS = 20.0
TARGET_GAP_MAX_MS = 100.0
TARGET_ESTOP_E2E_MS = 300.0
TARGET_RSS_GROWTH_MB = 50.0


class SetupError(Exception):
    """The benchmark could not start (exit code 2, one line)."""


# --- small helpers ---------------------------------------------------------------------

def percentile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    s = sorted(values)
    return s[min(len(s) - 1, max(0, int(round(q / 100 * (len(s) - 1)))))]


def median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def fmt(value: float | None, spec: str = ".1f", unit: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value:{spec}}{unit}"


def number(data: dict[str, Any] | None, key: str) -> float | None:
    """A numeric field of a server answer, None when absent (older servers) or not a number."""
    value = (data or {}).get(key)
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


@dataclass
class Budget:
    """Where every attacker loop stops: its deadline, the stop event, or its parent gone."""

    deadline: float  # time.monotonic(), shared by all processes on Linux
    stop: Any  # a multiprocessing Event
    parent: int

    def left(self) -> float:
        return max(0.0, self.deadline - time.monotonic())

    def running(self) -> bool:
        return self.left() > 0 and not self.stop.is_set() and os.getppid() == self.parent

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(max(0.0, min(seconds, self.left())))


@dataclass
class Tally:
    """What one kind of attack did: outcomes counted, answer times, free-form figures."""

    counts: Counter[str] = field(default_factory=Counter)
    times_ms: list[float] = field(default_factory=list)
    extra: dict[str, float] = field(default_factory=dict)

    def add(self, outcome: str | int, ms: float | None = None) -> None:
        self.counts[str(outcome)] += 1
        if ms is not None and len(self.times_ms) < 100_000:
            self.times_ms.append(ms)

    def summary(self) -> dict[str, Any]:
        return {"counts": dict(self.counts), "p50_ms": percentile(self.times_ms, 50),
                "max_ms": max(self.times_ms) if self.times_ms else None, **self.extra}


def retry_after_s(response: httpx.Response) -> float:
    """How long to back off after a 503 (briefly: at most 1 s whatever the server asks)."""
    try:
        return min(1.0, max(0.05, float(response.headers.get("retry-after", "0.2"))))
    except ValueError:
        return 0.2


def http_client(base_url: str, headers: dict[str, str] | None = None, timeout: float = 10.0) -> httpx.AsyncClient:
    # trust_env=False: no proxy from the environment may route loop-back traffic elsewhere.
    return httpx.AsyncClient(base_url=base_url, headers=headers, timeout=timeout, trust_env=False)


# --- the server ------------------------------------------------------------------------

def _die_with_parent() -> None:
    """In the server's child: SIGTERM it if this benchmark dies without cleaning up (Linux)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


@dataclass
class Server:
    proc: subprocess.Popen[str]
    url: str  # http://127.0.0.1:PORT
    port: int
    stderr_path: Path
    foxglove_port: int | None = None
    mavlink_port: int | None = None

    def last_error(self) -> str:
        try:
            lines = self.stderr_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return lines[-1] if lines else ""


def _drain(stream: Any) -> None:
    """Keep reading the server's stdout, so that a chatty server never blocks on a full pipe."""
    with contextlib.suppress(OSError, ValueError):
        for _ in stream:
            pass


#: What ``acrov serve`` prints at start: the console's URL, the Foxglove server's, the MAVLink endpoint's socket.
_CONSOLE = re.compile(r"console:\s+http://([^/:]+):(\d+)/")
_FOXGLOVE = re.compile(r"Foxglove:\s+ws://([^/:\s]+):(\d+)")
_MAVLINK = re.compile(r"udpin:\S+ \(bound ([^:\s]+):(\d+)\)")


def start_server(rate: float, runs: Path, *, doors: bool = False, camera_url: str | None = None) -> Server:
    """``acrov serve`` on loop-back, free ports; ``doors``: with ``--foxglove-port 0 --mavlink udpin:127.0.0.1:0``."""
    exe = Path(sys.executable).with_name("acrov")
    cmd = [str(exe) if exe.exists() else "acrov", "serve", "--host", HOST, "--port", "0", "--viser-port", "0",
           "--rate", f"{rate:g}", "--runs", str(runs)]
    if camera_url:  # issue 32: the camera recorded with the run (acrov camera-test)
        cmd += ["--camera-url", camera_url]
    if doors:
        cmd += ["--foxglove-port", "0", "--mavlink", f"udpin:{HOST}:0"]
    stderr_path = runs / "server.stderr"
    with stderr_path.open("w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True,
                                env={**os.environ, "ACROV_TOKEN": TOKEN}, preexec_fn=_die_with_parent)
    assert proc.stdout is not None
    wanted = [_CONSOLE] + ([_FOXGLOVE, _MAVLINK] if doors else [])
    found: dict[re.Pattern[str], tuple[str, int]] = {}
    deadline = time.monotonic() + 120  # a loaded machine starts a server slowly (35 s seen at load 25)
    while time.monotonic() < deadline and len(found) < len(wanted):
        line = proc.stdout.readline()
        for pattern in wanted:
            m = pattern.search(line)
            if m:
                found[pattern] = (m.group(1), int(m.group(2)))
        if not line and proc.poll() is not None:
            break
    stray = [host for host, _ in found.values() if host != HOST]
    if len(found) < len(wanted) or stray:
        stop_server(proc)
        why = f"it listens on {stray[0]}, not on {HOST}" if stray else (
            Server(proc, "", 0, stderr_path).last_error() or "no message")
        raise SetupError(f"the server did not start ({why})")
    threading.Thread(target=_drain, args=(proc.stdout,), daemon=True).start()
    port = found[_CONSOLE][1]
    return Server(proc, f"http://{HOST}:{port}", port, stderr_path,
                  foxglove_port=found[_FOXGLOVE][1] if doors else None,
                  mavlink_port=found[_MAVLINK][1] if doors else None)


def stop_server(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
    if proc.stdout is not None:
        with contextlib.suppress(OSError):
            proc.stdout.close()


def _children(pid: int) -> list[int]:
    kids: list[int] = []
    for path in Path(f"/proc/{pid}/task").glob("*/children"):
        with contextlib.suppress(OSError, ValueError):
            kids += [int(x) for x in path.read_text().split()]
    return kids


def _vmrss_kb(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def tree_rss_mb(pid: int) -> float | None:
    """Resident memory of a process and all its descendants [MB] (None if it is gone)."""
    own = _vmrss_kb(pid)
    if own is None:
        return None
    total, stack, seen = 0, [pid], set()
    while stack:
        p = stack.pop()
        if p in seen:
            continue
        seen.add(p)
        total += _vmrss_kb(p) or 0
        stack += _children(p)
    return total / 1024


