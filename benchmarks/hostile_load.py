"""Hostile-load benchmark (not a test): does the control loop keep its period while the web is attacked?

Starts ``acrov serve --rate 10`` in a subprocess on loopback, uploads one 100 000-point
trajectory (with the token), arms the vehicle (auto depth 0.3 m, so that it flies with thrust),
waits for a warm-up, then attacks it for ``--seconds`` from three attacker processes (asyncio,
httpx, websockets and raw sockets; 127.0.0.1 only):

- big bodies without the token: PUT /api/setpoint and POST /api/trajectories with 20-50 MB,
  with a Content-Length and chunked (expected: 401 or 413 quickly, connection closed);
- big GETs: several clients GET /api/trajectories/{id} of the 100 000-point trajectory in a loop;
- a validation flood: several clients POST /api/controller/gains/validate with random gains;
- slow connections: partial headers a byte every 2 s, and complete headers with a Content-Length
  whose body trickles a byte every 2 s (without the token to /api/setpoint, with it to
  /api/trajectories);
- 50 stalled WebSocket clients (handshake, then never read) and 50 reading ones.

With ``--doors all`` the server also serves the live Foxglove topics (``--foxglove-port 0``) and a
MAVLink endpoint (``--mavlink udpin:127.0.0.1:0``), their ports read from what it prints at start,
and three more attacker processes knock on those doors:

- Foxglove clients (subprotocol ``foxglove.sdk.v1``): 50 stalled ones (raw sockets with a 4 kB
  receive buffer: handshake, read the advertisement, send a subscribe frame masked here for every
  channel, then stop reading, so that the kernel's window closes and the SDK's sends stall) and
  20 that read everything (websockets), counting the periods missing from ``/vehicle/state``;
- Foxglove abuse: a connect / subscribe / first message / close-or-abort churn from 5 clients,
  garbage (random bytes, HTTP without upgrade, the wrong or no subprotocol, a frame header claiming
  2^62 bytes, a 20 MB text frame, bursts of invalid messages) and one client flooding 1-byte frames
  that are not JSON;
- MAVLink: ``benchmarks/mavlink_flood.py``'s attacker (random 60 kB datagrams, unsigned
  COMMAND_LONGs, wrong-key signatures, from 16 source ports) as fast as it sends.

Halfway through, a newcomer checks that each door still serves (the first ``/vehicle/state``
message; a HEARTBEAT back for unsigned HEARTBEATs); the MAVLink endpoint's counters come from
``/api/health``, the kernel's drops at its socket from ``/proc/net/udp``. The default (``--doors
web``) is the attack above alone, comparable with the figures before.

Meanwhile this (measuring) process sends an E-STOP every 5 s after a warm-up, re-arming the
vehicle before each so that the transition to zero thrust is real. A 503 with Retry-After
from the server is counted and backed off from, not treated as an error. Reports:

- periods run / due: ``steps`` of GET /api/health at the start and end of the attack window,
  against the window's wall time / the wall-clock period;
- tick gaps (time between period starts), p99 and max: the server's ``gap_p99_ms`` /
  ``gap_max_ms`` over the window, or, if it has none, from the ``wall`` stamps of consecutive
  telemetry frames seen by a dedicated 50 Hz reader here (the source is printed); the targets
  bound how much longer than the period they are (a 10 Hz gap is 100 ms when all is well);
- E-STOP latency inside the loop (the server's ``estop_latency_ms`` after each E-STOP) and end to
  end (just before POST /api/estop to the first frame with ``mode.active == "estop"`` on a
  dedicated reader here), max and median;
- the server's RSS (its process tree, from /proc) before and after the attack, the load average
  and CPU count, PASS/FAIL per target, what the attackers did and were answered, and the size of
  the server's log with its warnings and errors counted by logger.

Run: ``.venv/bin/python benchmarks/hostile_load.py [--seconds 30] [--doors web|all] [--json]``
(about the attack time plus 15 s). Exit code 0 after printing whatever the figures; 2 when the set-up fails.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import json
import math
import multiprocessing as mp
import os
import random
import re
import signal
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Awaitable, Callable, Iterator

import httpx
import websockets
from websockets.asyncio.client import connect as ws_connect

from acrov_core.jsonable import jsonable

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
    deadline = time.monotonic() + 30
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


# --- attackers: raw HTTP on sockets ------------------------------------------------------

_BLOCK = b"x" * (256 * 1024)


async def _open(port: int, rcvbuf: int | None = None) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
    if rcvbuf is None:
        return await asyncio.wait_for(asyncio.open_connection(HOST, port), 5.0)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)  # a small window: the server's sends stall
    sock.setblocking(False)
    try:
        await asyncio.wait_for(asyncio.get_running_loop().sock_connect(sock, (HOST, port)), 5.0)
    except BaseException:
        sock.close()
        raise
    return await asyncio.open_connection(sock=sock)


def _close(writer: asyncio.StreamWriter) -> None:
    with contextlib.suppress(Exception):
        writer.close()


async def _read_status(reader: asyncio.StreamReader) -> int | None:
    """The status of an HTTP answer (its headers read), None if the server closed without one."""
    line = await reader.readline()
    if not line:
        return None
    parts = line.split()
    status = int(parts[1]) if len(parts) > 1 and parts[1].isdigit() else 0
    for _ in range(200):
        if (await reader.readline()) in (b"\r\n", b"\n", b""):
            break
    return status


async def _closed_by_server(reader: asyncio.StreamReader, within_s: float) -> bool:
    """Whether the server closes the connection within ``within_s`` (the answer's body is discarded)."""
    try:
        async with asyncio.timeout(within_s):
            while await reader.read(65536):
                pass
        return True
    except (ConnectionError, OSError):
        return True
    except TimeoutError:
        return False


def _body_head(port: int, path: str, size: int, chunked: bool) -> bytes:
    method = "PUT" if path == "/api/setpoint" else "POST"
    framing = "Transfer-Encoding: chunked" if chunked else f"Content-Length: {size}"
    return (f"{method} {path} HTTP/1.1\r\nHost: {HOST}:{port}\r\nContent-Type: application/json\r\n"
            f"{framing}\r\n\r\n").encode()


def _body_blocks(size: int, chunked: bool) -> Iterator[bytes]:
    """A syntactically plausible JSON body of ``size`` bytes, in blocks, chunk-framed if asked."""
    prefix, suffix = b'{"depth_m": 0.3, "pad": "', b'"}'

    def framed(block: bytes) -> bytes:
        return b"%x\r\n%s\r\n" % (len(block), block) if chunked else block

    yield framed(prefix)
    left = size - len(prefix) - len(suffix)
    while left > 0:
        block = _BLOCK[:min(left, len(_BLOCK))]
        left -= len(block)
        yield framed(block)
    yield framed(suffix)
    if chunked:
        yield b"0\r\n\r\n"


async def big_body(port: int, path: str, size: int, chunked: bool,
                   limit_s: float) -> tuple[str, bool, float | None, int]:
    """One unauthenticated request with a ``size``-byte body: (outcome, closed, answer [ms], bytes sent)."""
    t0 = time.perf_counter()
    reader, writer = await _open(port)
    answer = asyncio.create_task(_read_status(reader))
    sent, outcome, closed, answer_ms = 0, "no answer", False, None
    try:
        async with asyncio.timeout(limit_s):
            writer.write(_body_head(port, path, size, chunked))
            for block in _body_blocks(size, chunked):
                if answer.done():
                    break
                writer.write(block)
                await writer.drain()
                sent += len(block)
    except (ConnectionError, OSError):
        closed = True  # the server stopped us mid-body
    except TimeoutError:
        outcome = "timeout"
    try:
        async with asyncio.timeout(max(0.5, limit_s - (time.perf_counter() - t0))):
            status = await answer
        answer_ms = (time.perf_counter() - t0) * 1e3
        outcome = "closed before answer" if status is None else str(status)
        closed = closed or status is None or await _closed_by_server(reader, 2.0)
    except (ConnectionError, OSError):
        outcome, closed = "reset", True
    except TimeoutError:
        outcome = "timeout"
    finally:
        answer.cancel()
        _close(writer)
    return outcome, closed, answer_ms, sent


async def attack_big_bodies(port: int, budget: Budget, workers: int = 2, per_worker: int = 200) -> dict[str, Any]:
    kinds = [(f"{path.rsplit('/', 1)[1]} {'chunked' if chunked else 'length'}", path, chunked)
             for path in ("/api/setpoint", "/api/trajectories") for chunked in (False, True)]
    tallies = {name: Tally() for name, _, _ in kinds}
    sent_mb: list[float] = []

    async def worker(index: int) -> None:
        for i in range(per_worker):
            if not budget.running():
                return
            name, path, chunked = kinds[(index + i) % len(kinds)]
            tally = tallies[name]
            size = random.randint(20, 50) * MB
            try:
                outcome, closed, ms, sent = await big_body(port, path, size, chunked, min(15.0, budget.left() + 1))
            except (ConnectionError, OSError, TimeoutError):
                tally.add("connect failed")
                await budget.sleep(0.2)
                continue
            tally.add(outcome, ms)
            tally.counts["closed" if closed else "kept open"] += 1
            sent_mb.append(sent / MB)

    await asyncio.gather(*(worker(i) for i in range(workers)))
    out: dict[str, Any] = {name: t.summary() for name, t in tallies.items()}
    out["sent_mb_mean"] = statistics.fmean(sent_mb) if sent_mb else None
    return out


# --- attackers: big GETs and the validation flood ----------------------------------------

async def _big_trajectory_id(url: str) -> tuple[str, int]:
    """The uploaded 100 000-point trajectory (else the largest stored one) and its points."""
    async with http_client(url) as http:
        items = (await http.get("/api/trajectories")).json()
    best = max(items, key=lambda item: (item.get("name") == "big", item.get("points", 0)))
    return str(best["id"]), int(best.get("points", 0))


async def _request_loop(budget: Budget, tally: Tally, send: Callable[[], Awaitable[httpx.Response]],
                        limit: int) -> None:
    """Send until the budget ends: count statuses, back off briefly on 503, pause after errors."""
    for _ in range(limit):
        if not budget.running():
            return
        t0 = time.perf_counter()
        try:
            response = await send()
        except httpx.TimeoutException:
            tally.add("timeout")
            continue
        except httpx.HTTPError as exc:
            tally.add(type(exc).__name__)
            await budget.sleep(0.1)
            continue
        tally.add(response.status_code, (time.perf_counter() - t0) * 1e3)
        if response.status_code == 503:
            await budget.sleep(retry_after_s(response))


async def attack_big_gets(url: str, budget: Budget, clients: int = 3, per_client: int = 2000) -> dict[str, Any]:
    tally = Tally()
    try:
        tid, points = await _big_trajectory_id(url)
    except (httpx.HTTPError, ValueError, KeyError, TypeError) as exc:
        return {"counts": {f"no trajectory ({type(exc).__name__})": 1}}
    tally.extra["points"] = points
    received: list[int] = []

    async def client() -> None:
        async with http_client(url, timeout=min(15.0, budget.left() + 1)) as http:
            async def send() -> httpx.Response:
                response = await http.get(f"/api/trajectories/{tid}")
                received.append(len(response.content))
                return response
            await _request_loop(budget, tally, send, per_client)

    await asyncio.gather(*(client() for _ in range(clients)))
    tally.extra["mb_per_answer"] = max(received) / MB if received else 0.0
    return tally.summary()


async def attack_validation(url: str, budget: Budget, clients: int = 4, per_client: int = 20_000) -> dict[str, Any]:
    tally = Tally()

    async def client() -> None:
        async with http_client(url, timeout=10.0) as http:
            await _request_loop(budget, tally, lambda: http.post(
                "/api/controller/gains/validate", json={"depth_kp": 5.0 + random.random()}), per_client)

    await asyncio.gather(*(client() for _ in range(clients)))
    return tally.summary()


# --- attackers: slow connections ---------------------------------------------------------

async def slow_connection(port: int, head: bytes, trickle: bytes, interval_s: float,
                          budget: Budget) -> tuple[str, float]:
    """Send ``head`` then ``trickle`` a byte every ``interval_s``: (what ended it, seconds open)."""
    t0 = time.monotonic()
    reader, writer = await _open(port)
    answer = asyncio.create_task(_read_status(reader))
    outcome = "open at end"
    try:
        writer.write(head)
        await writer.drain()
        for i in range(len(trickle)):
            await asyncio.wait({answer}, timeout=min(interval_s, budget.left()))
            if answer.done() or not budget.running():
                break
            writer.write(trickle[i:i + 1])
            await writer.drain()
        if answer.done():
            status = answer.result()
            outcome = "closed without answer" if status is None else str(status)
    except (ConnectionError, OSError):
        outcome = "reset"
    finally:
        answer.cancel()
        _close(writer)
    return outcome, time.monotonic() - t0


def _slow_kinds(port: int) -> dict[str, tuple[bytes, bytes]]:
    """Name -> (head, trickle): partial headers, and complete headers whose body trickles."""
    host = f"Host: {HOST}:{port}\r\n"
    return {
        "slow headers": (f"GET /api/health HTTP/1.1\r\n{host}X-Slow: ".encode(), b"a" * 10_000),
        "slow body, no token": (f"PUT /api/setpoint HTTP/1.1\r\n{host}Content-Type: application/json\r\n"
                                "Content-Length: 10000\r\n\r\n".encode(), b'{"depth_m": 0.3, "pad": "' + b"x" * 9000),
        "slow body, token": (f"POST /api/trajectories HTTP/1.1\r\n{host}Content-Type: text/csv\r\n"
                             f"Authorization: Bearer {TOKEN}\r\nContent-Length: 100000\r\n\r\n".encode(),
                             b"t_s,depth_m,pitch_rad\n" + b"0,0.1,0\n" * 1000),
    }


async def attack_slow(port: int, budget: Budget, per_kind: dict[str, int] | None = None,
                      interval_s: float = 2.0, reconnects: int = 10) -> dict[str, Any]:
    per_kind = per_kind or {"slow headers": 20, "slow body, no token": 10, "slow body, token": 10}
    kinds = _slow_kinds(port)
    tallies = {name: Tally() for name in per_kind}

    async def slot(name: str) -> None:
        head, trickle = kinds[name]
        for _ in range(reconnects):
            if not budget.running():
                return
            try:
                outcome, open_s = await slow_connection(port, head, trickle, interval_s, budget)
            except (ConnectionError, OSError, TimeoutError):
                tallies[name].add("connect failed")
                await budget.sleep(0.5)
                continue
            tallies[name].add(outcome, open_s * 1e3)  # how long the server let it hang on

    await asyncio.gather(*(slot(name) for name, n in per_kind.items() for _ in range(n)))
    return {name: t.summary() for name, t in tallies.items()}


# --- attackers: WebSockets ---------------------------------------------------------------

def _tcp_state(writer: asyncio.StreamWriter) -> str:
    """The socket's TCP state without reading it: open, or closed by the server (FIN or RST)."""
    sock = writer.get_extra_info("socket")
    try:
        state = sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_INFO, 8)[0]
    except (OSError, AttributeError):
        return "unknown"
    # A graceful close stays invisible while the server's unsent frames fill our zero window
    # (its FIN queues behind them); an abort (RST) shows at once.
    return {1: "no close seen", 8: "closed by server", 7: "reset by server"}.get(state, f"tcp state {state}")


async def _stalled_ws(port: int, rate: float) -> tuple[str, asyncio.StreamWriter | None]:
    """A WebSocket handshake on a raw socket with a small receive buffer; then it is never read."""
    reader, writer = await _open(port, rcvbuf=4096)
    key = base64.b64encode(os.urandom(16)).decode()
    writer.write((f"GET /ws/telemetry?rate={rate:g} HTTP/1.1\r\nHost: {HOST}:{port}\r\nUpgrade: websocket\r\n"
                  f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
    try:
        head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), 10.0)
    except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, ConnectionError, TimeoutError):
        _close(writer)
        return "handshake failed", None
    status = head.split(b"\r\n", 1)[0].split()
    if len(status) < 2 or status[1] != b"101":
        _close(writer)
        return (status[1].decode() if len(status) > 1 else "bad answer"), None
    writer.transport.pause_reading()  # type: ignore[attr-defined]
    # From here on not even asyncio's buffer reads it: the server sees a client that never reads.
    return "connected", writer


async def attack_stalled_ws(port: int, budget: Budget, clients: int = 50, rate: float = 20.0) -> dict[str, Any]:
    return await hold_stalled([_stalled_ws(port, rate) for _ in range(clients)], budget)


async def hold_stalled(opens: list[Awaitable[tuple[str, asyncio.StreamWriter | None]]],
                       budget: Budget) -> dict[str, Any]:
    """Open the stalled clients, keep them until the budget ends, then count how each connection stands."""
    tally = Tally()
    writers: list[asyncio.StreamWriter] = []
    for result in await asyncio.gather(*opens, return_exceptions=True):
        if isinstance(result, BaseException):
            tally.add(f"connect failed ({type(result).__name__})")
            continue
        tally.add(result[0])
        if result[1] is not None:
            writers.append(result[1])
    while budget.running():
        await budget.sleep(0.5)
    for writer in writers:
        tally.counts[_tcp_state(writer)] += 1
        _close(writer)
    return tally.summary()


async def _reader_session(url: str, budget: Budget, stats: Counter[str]) -> None:
    async with ws_connect(url, proxy=None, compression=None, max_size=None, open_timeout=10,
                          ping_interval=None, close_timeout=1) as ws:
        stats["connected"] += 1
        for _ in range(10_000_000):
            if not budget.running():
                return
            try:
                message = await asyncio.wait_for(ws.recv(), min(1.0, budget.left() + 0.01))
            except TimeoutError:
                continue
            stats["frames"] += 1
            tail = message[message.rfind(",") + 1:] if isinstance(message, str) else ""
            if tail.startswith('"dropped":'):
                stats["max_dropped"] = max(stats["max_dropped"], int(tail[10:].rstrip("}") or 0))


async def attack_reading_ws(port: int, budget: Budget, clients: int = 50, rate: float = 20.0,
                            reconnects: int = 5) -> dict[str, Any]:
    url = f"ws://{HOST}:{port}/ws/telemetry?rate={rate:g}"
    stats: Counter[str] = Counter(max_dropped=0)

    async def client() -> None:
        for _ in range(reconnects):
            if not budget.running():
                return
            try:
                await _reader_session(url, budget, stats)
            except (websockets.WebSocketException, OSError, TimeoutError) as exc:
                stats[f"lost ({type(exc).__name__})"] += 1
                await budget.sleep(0.5)

    await asyncio.gather(*(client() for _ in range(clients)))
    return dict(stats)


# --- attackers: the Foxglove WebSocket server (--doors all) --------------------------------

FOXGLOVE_PROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk 0.30 accepts (docs/recordings.md, "Protocol")
_GARBAGE_LIMIT_MB = 32  # what one huge-frame attack pushes at most before giving up


def ws_frame(payload: bytes, opcode: int = 1, *, length: int | None = None) -> bytes:
    """A client WebSocket frame (FIN set, masked as RFC 6455 requires); ``length`` may claim more than ``payload``."""
    n = len(payload) if length is None else length
    if n < 126:
        head = bytes([0x80 | opcode, 0x80 | n])
    elif n < 1 << 16:
        head = bytes([0x80 | opcode, 0x80 | 126]) + struct.pack("!H", n)
    else:
        head = bytes([0x80 | opcode, 0x80 | 127]) + struct.pack("!Q", n)
    key = os.urandom(4)
    if not payload:
        return head + key
    keys = (key * (len(payload) // 4 + 1))[:len(payload)]
    masked = (int.from_bytes(payload, "big") ^ int.from_bytes(keys, "big")).to_bytes(len(payload), "big")
    return head + key + masked


async def read_ws_frame(reader: asyncio.StreamReader) -> tuple[int, bytes]:
    """One server frame: (opcode, payload); the server's frames are not masked, but a mask is undone."""
    b0, b1 = await reader.readexactly(2)
    n = b1 & 0x7F
    if n == 126:
        n = struct.unpack("!H", await reader.readexactly(2))[0]
    elif n == 127:
        n = struct.unpack("!Q", await reader.readexactly(8))[0]
    key = await reader.readexactly(4) if b1 & 0x80 else b""
    data = await reader.readexactly(n)
    if key:
        data = bytes(b ^ key[i % 4] for i, b in enumerate(data))
    return b0 & 0x0F, data


def _upgrade(port: int, protocol: str | None, path: str = "/") -> bytes:
    key = base64.b64encode(os.urandom(16)).decode()
    offer = f"Sec-WebSocket-Protocol: {protocol}\r\n" if protocol else ""
    return (f"GET {path} HTTP/1.1\r\nHost: {HOST}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n{offer}\r\n").encode()


async def _foxglove_open(port: int, *, rcvbuf: int | None = None, protocol: str | None = FOXGLOVE_PROTOCOL
                         ) -> tuple[int | None, asyncio.StreamReader, asyncio.StreamWriter]:
    """A raw socket through the WebSocket handshake: (HTTP status or None if closed, reader, writer)."""
    reader, writer = await _open(port, rcvbuf)
    try:
        writer.write(_upgrade(port, protocol))
        status = await asyncio.wait_for(_read_status(reader), 10.0)
    except BaseException:
        _close(writer)
        raise
    return status, reader, writer


async def _advertised(reader: asyncio.StreamReader) -> list[int]:
    """Read the server's frames up to its first advertisement: the channel ids it offers."""
    for _ in range(100):
        opcode, data = await read_ws_frame(reader)
        if opcode == 8:
            raise ConnectionError("closed by the server before advertising")
        if opcode == 1:
            message = json.loads(data)
            if message.get("op") == "advertise":
                return [int(c["id"]) for c in message.get("channels", [])]
    return []


def _subscribe_all(channel_ids: list[int]) -> bytes:
    subs = [{"id": i + 1, "channelId": c} for i, c in enumerate(channel_ids)]
    return json.dumps({"op": "subscribe", "subscriptions": subs}).encode()


async def _stalled_foxglove(port: int) -> tuple[str, asyncio.StreamWriter | None]:
    """Handshake and subscribe to every channel on a raw socket with a small receive buffer, then never read."""
    try:
        status, reader, writer = await _foxglove_open(port, rcvbuf=4096)
    except (ConnectionError, OSError, TimeoutError):
        return "connect failed", None
    try:
        if status != 101:
            _close(writer)
            return ("closed before answer" if status is None else str(status)), None
        channels = await asyncio.wait_for(_advertised(reader), 10.0)
        writer.write(ws_frame(_subscribe_all(channels)))
        await writer.drain()
    except (ConnectionError, OSError, TimeoutError, asyncio.IncompleteReadError, ValueError, KeyError):
        _close(writer)
        return "handshake failed", None
    writer.transport.pause_reading()  # type: ignore[attr-defined]
    # Not even asyncio's buffer reads on: the kernel's small buffer fills, the window closes, the server's sends stall.
    return f"subscribed to {len(channels)} channels", writer


def _foxglove_client(port: int) -> Any:
    return ws_connect(f"ws://{HOST}:{port}", subprotocols=[FOXGLOVE_PROTOCOL],  # type: ignore[list-item]
                      proxy=None, compression=None, max_size=None, open_timeout=10, ping_interval=None,
                      close_timeout=1)


async def _subscribe_on_advertise(ws: Any, message: str, topics: dict[int, str]) -> None:
    """On an advertisement, subscribe to each channel in it (subscription ids numbered from 1 per client)."""
    msg = json.loads(message)
    if msg.get("op") != "advertise":
        return
    fresh = []
    for ch in msg.get("channels", []):
        sub = len(topics) + 1
        topics[sub] = str(ch.get("topic"))
        fresh.append({"id": sub, "channelId": ch["id"]})
    if fresh:
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": fresh}))


async def _foxglove_reader_session(port: int, budget: Budget, period_ms: float, stats: Counter[str]) -> None:
    """A client that subscribes to everything and reads it all; /vehicle/state's log-time gaps say what it lost."""
    async with _foxglove_client(port) as ws:
        stats["connected"] += 1
        topics: dict[int, str] = {}
        last_ns: int | None = None
        while budget.running():
            try:
                message = await asyncio.wait_for(ws.recv(), min(1.0, budget.left() + 0.01))
            except TimeoutError:
                continue
            if isinstance(message, str):
                await _subscribe_on_advertise(ws, message, topics)
                if '"op":"status"' in message.replace(" ", ""):
                    stats["status messages"] += 1
                continue
            if not message or message[0] != 1 or len(message) < 13:
                stats["other binary"] += 1
                continue
            sub, log_ns = struct.unpack_from("<IQ", message, 1)
            stats["messages"] += 1
            stats["bytes"] += len(message)
            if topics.get(sub) == "/vehicle/state":
                if last_ns is not None and log_ns > last_ns:
                    gap_ms = (log_ns - last_ns) / 1e6
                    stats["state_gap_max_ms"] = max(stats["state_gap_max_ms"], round(gap_ms))
                    stats["state_lost"] += max(0, round(gap_ms / period_ms) - 1)  # periods missing between two
                last_ns = log_ns


async def attack_foxglove_readers(port: int, budget: Budget, period_ms: float, clients: int = 20,
                                  reconnects: int = 5) -> dict[str, Any]:
    stats: Counter[str] = Counter(state_gap_max_ms=0, state_lost=0)

    async def client() -> None:
        for _ in range(reconnects):
            if not budget.running():
                return
            try:
                await _foxglove_reader_session(port, budget, period_ms, stats)
            except (websockets.WebSocketException, OSError, TimeoutError, ValueError) as exc:
                stats[f"lost ({type(exc).__name__})"] += 1
                await budget.sleep(0.5)

    await asyncio.gather(*(client() for _ in range(clients)))
    return dict(stats)


async def _churn_once(port: int, abort: bool) -> tuple[str, float]:
    """Connect, subscribe to everything, wait for the first message, then close (or drop the TCP connection)."""
    t0 = time.perf_counter()
    async with _foxglove_client(port) as ws:
        topics: dict[int, str] = {}
        async with asyncio.timeout(10.0):
            while True:
                message = await ws.recv()
                if isinstance(message, str):
                    await _subscribe_on_advertise(ws, message, topics)
                elif message[:1] == b"\x01":
                    break
        first_ms = (time.perf_counter() - t0) * 1e3
        if abort:
            ws.transport.abort()  # no close handshake: the server finds out from the RST
    return ("aborted by us" if abort else "closed by us"), first_ms


async def attack_foxglove_churn(port: int, budget: Budget, workers: int = 5) -> dict[str, Any]:
    tally = Tally()

    async def worker(k: int) -> None:
        for i in range(100_000):
            if not budget.running():
                return
            try:
                outcome, ms = await _churn_once(port, abort=(i + k) % 2 == 1)
                tally.add(outcome, ms)  # time to the first message
            except (websockets.WebSocketException, OSError, TimeoutError, ValueError) as exc:
                tally.add(f"failed ({type(exc).__name__})")
                await budget.sleep(0.2)

    await asyncio.gather(*(worker(k) for k in range(workers)))
    return tally.summary()


async def _server_frames(reader: asyncio.StreamReader, seen: Counter[str]) -> None:
    """Read what the server sends until it closes: its close code and status messages land in ``seen``."""
    with contextlib.suppress(asyncio.IncompleteReadError, ConnectionError, OSError, ValueError):
        while True:
            opcode, data = await read_ws_frame(reader)
            if opcode == 8:
                seen[f"close {struct.unpack('!H', data[:2])[0] if len(data) >= 2 else 'without code'}"] += 1
                return
            if opcode == 1 and b'"status"' in data:
                seen["status"] += 1
    seen["closed by the server"] += 1  # without a close frame


#: An attack after the handshake: (writer, whether the server has closed, bytes sent so far [list of one]).
Attack = Callable[[asyncio.StreamWriter, Callable[[], bool], list[int]], Awaitable[None]]
Outcome = tuple[str, float, int]  # how the server answered, after how long [ms], bytes sent


async def _after_handshake(port: int, attack: Attack, settle_s: float) -> Outcome:
    """Handshake, read the server's frames while ``attack`` writes, then say how the server answered."""
    t0 = time.perf_counter()
    status, reader, writer = await _foxglove_open(port)
    if status != 101:
        _close(writer)
        return f"handshake {status}", (time.perf_counter() - t0) * 1e3, 0
    seen: Counter[str] = Counter()
    sent = [0]
    frames = asyncio.create_task(_server_frames(reader, seen))
    try:
        await attack(writer, frames.done, sent)  # it stops once the server closed
        await asyncio.wait({frames}, timeout=settle_s)
    except (ConnectionError, OSError):
        await asyncio.wait({frames}, timeout=1.0)
        seen["reset while sending"] += 1
    finally:
        frames.cancel()
        _close(writer)
    ends = [k for k in seen if k.startswith(("close", "reset"))]
    outcome = ends[0] if ends else "kept open"
    if seen["status"]:
        outcome += f", {seen['status']} status answers"
    return outcome, (time.perf_counter() - t0) * 1e3, sent[0]


def _pusher(head: bytes, size: int) -> Attack:
    """Write ``head`` then up to ``size`` bytes of filler, until the server closes."""
    async def push(writer: asyncio.StreamWriter, stopped: Callable[[], bool], sent: list[int]) -> None:
        writer.write(head)
        while sent[0] < size and not stopped():
            block = _BLOCK[:min(len(_BLOCK), size - sent[0])]
            writer.write(block)
            await asyncio.wait_for(writer.drain(), 10.0)
            sent[0] += len(block)
    return push


def _bad_messages(messages: list[bytes], count: int) -> Attack:
    async def send(writer: asyncio.StreamWriter, stopped: Callable[[], bool], sent: list[int]) -> None:
        for i in range(count):
            frame = ws_frame(messages[i % len(messages)]) if i % 5 else ws_frame(b"\xff" + os.urandom(64), 2)
            writer.write(frame)
            sent[0] += len(frame)
        await writer.drain()
    return send


async def _junk_then_answer(port: int, data: bytes) -> Outcome:
    """Send ``data`` (no WebSocket handshake, or one the server should refuse) and read what comes back."""
    t0 = time.perf_counter()
    reader, writer = await _open(port)
    try:
        writer.write(data)
        await writer.drain()
        status = await asyncio.wait_for(_read_status(reader), 5.0)
        outcome = "closed without answer" if status is None else str(status)
    except TimeoutError:
        outcome = "no answer in 5 s"
    except (ConnectionError, OSError):
        outcome = "reset"
    finally:
        _close(writer)
    return outcome, (time.perf_counter() - t0) * 1e3, len(data)


def _garbage_kinds(port: int) -> dict[str, Callable[[], Awaitable[Outcome]]]:
    junk = os.urandom(64 * 1024)
    plain_get = f"GET / HTTP/1.1\r\nHost: {HOST}:{port}\r\n\r\n".encode()
    bad = [b"not json", json.dumps({"op": "nope"}).encode(),
           json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": 999_999}]}).encode(),
           json.dumps({"op": "unsubscribe", "subscriptionIds": [12345]}).encode()]
    # The huge frames' filler is not masked as the key says (it is junk either way): their size is what is tested.
    huge_header = _pusher(ws_frame(b"", 2, length=1 << 62), _GARBAGE_LIMIT_MB * MB)
    huge_text = _pusher(ws_frame(b"", 1, length=20 * MB), 20 * MB)
    bad_200 = _bad_messages(bad, 200)
    return {
        "64 kB of random bytes": lambda: _junk_then_answer(port, junk),
        "HTTP GET without upgrade": lambda: _junk_then_answer(port, plain_get),
        "upgrade offering foxglove.websocket.v1 only": lambda: _junk_then_answer(
            port, _upgrade(port, "foxglove.websocket.v1")),
        "upgrade offering no subprotocol": lambda: _junk_then_answer(port, _upgrade(port, None)),
        f"frame header claiming 2^62 bytes, then up to {_GARBAGE_LIMIT_MB} MB": lambda: _after_handshake(
            port, huge_header, 2.0),
        "20 MB text frame": lambda: _after_handshake(port, huge_text, 2.0),
        "200 bad messages (not JSON, unknown op, unknown channel, binary junk)": lambda: _after_handshake(
            port, bad_200, 1.0),
    }


async def attack_foxglove_garbage(port: int, budget: Budget, workers: int = 3) -> dict[str, Any]:
    kinds = _garbage_kinds(port)
    tallies = {name: Tally() for name in kinds}
    sent_mb: dict[str, float] = {name: 0.0 for name in kinds}
    names = list(kinds)

    async def worker(k: int) -> None:
        for i in range(100_000):
            if not budget.running():
                return
            name = names[(i + k) % len(names)]
            try:
                outcome, ms, sent = await kinds[name]()
            except (ConnectionError, OSError, TimeoutError) as exc:
                tallies[name].add(f"failed ({type(exc).__name__})")
                await budget.sleep(0.2)
                continue
            tallies[name].add(outcome, ms)
            sent_mb[name] = max(sent_mb[name], sent / MB)

    await asyncio.gather(*(worker(k) for k in range(workers)))
    for name, t in tallies.items():
        t.extra["sent_mb_max"] = sent_mb[name]
    return {name: t.summary() for name, t in tallies.items()}


async def attack_foxglove_junk_flood(port: int, budget: Budget, connections: int = 1,
                                     batch: int = 1000) -> dict[str, Any]:
    """Tiny frames that are not JSON, as fast as ``connections`` clients send them (each one the server logs as
    an ERROR), reconnecting whenever the server closes; times: how long each connection lasted."""
    tally = Tally()
    frames = [0]
    burst = ws_frame(b"x") * batch

    async def flood(writer: asyncio.StreamWriter, stopped: Callable[[], bool], sent: list[int]) -> None:
        while budget.running() and not stopped():
            writer.write(burst)
            await asyncio.wait_for(writer.drain(), 10.0)
            sent[0] += batch  # frames, not bytes

    async def client() -> None:
        while budget.running():
            try:
                outcome, ms, sent = await _after_handshake(port, flood, 0.5)
            except (ConnectionError, OSError, TimeoutError) as exc:
                tally.add(f"failed ({type(exc).__name__})")
                await budget.sleep(0.2)
                continue
            tally.add(outcome, ms)
            frames[0] += sent

    await asyncio.gather(*(client() for _ in range(connections)))
    tally.extra["frames"] = frames[0]
    return tally.summary()


# --- attackers: the MAVLink endpoint (--doors all) ---------------------------------------

def mavlink_flood(port: int, budget: Budget) -> dict[str, Any]:
    """``benchmarks/mavlink_flood.py``'s attacker, as fast as it sends, until the deadline (what it sends:
    60 kB random datagrams, datagrams of 100 unsigned COMMAND_LONGs, wrong-key signed heartbeats, 16 source ports)."""
    here = str(Path(__file__).resolve().parent)
    if here not in sys.path:
        sys.path.insert(0, here)
    from mavlink_flood import _attack

    t0 = time.monotonic()
    _attack(port, budget.deadline, os.getpid())
    return {"seconds": time.monotonic() - t0}


# --- attacker processes ------------------------------------------------------------------

@dataclass(frozen=True)
class Doors:
    """Where the attackers knock (picklable: it goes to each attacker process)."""

    url: str  # http://127.0.0.1:PORT
    port: int  # the web's
    foxglove_port: int | None = None  # --doors all
    mavlink_port: int | None = None  # --doors all
    period_ms: float = 100.0  # the control period (what a Foxglove reader's lost periods are counted in)


WEB_GROUPS = ("bodies", "flood", "websockets")
DOOR_GROUPS = ("foxglove clients", "foxglove abuse", "mavlink")  # --doors all: each its own process


def _group_attacks(group: str, doors: Doors, budget: Budget) -> dict[str, Awaitable[dict[str, Any]]]:
    url, port = doors.url, doors.port
    if group == "bodies":
        return {"big bodies": attack_big_bodies(port, budget), "big GETs": attack_big_gets(url, budget)}
    if group == "flood":
        return {"validation flood": attack_validation(url, budget), "slow connections": attack_slow(port, budget)}
    if group == "websockets":
        return {"stalled WebSockets": attack_stalled_ws(port, budget),
                "reading WebSockets": attack_reading_ws(port, budget)}
    if group == "foxglove clients" and doors.foxglove_port:
        fox = doors.foxglove_port
        return {"stalled Foxglove clients": hold_stalled([_stalled_foxglove(fox) for _ in range(50)], budget),
                "reading Foxglove clients": attack_foxglove_readers(fox, budget, doors.period_ms)}
    if group == "foxglove abuse" and doors.foxglove_port:
        return {"Foxglove churn": attack_foxglove_churn(doors.foxglove_port, budget),
                "Foxglove garbage": attack_foxglove_garbage(doors.foxglove_port, budget),
                "Foxglove junk flood": attack_foxglove_junk_flood(doors.foxglove_port, budget)}
    if group == "mavlink" and doors.mavlink_port:
        return {"MAVLink flood": asyncio.to_thread(mavlink_flood, doors.mavlink_port, budget)}
    raise ValueError(f"no attacks for the group {group!r} with {doors}")


async def _run_group(group: str, doors: Doors, budget: Budget) -> dict[str, Any]:
    attacks = _group_attacks(group, doors, budget)
    hard_limit = budget.left() + 20.0  # what a stuck attack gets after the budget ends
    results = await asyncio.gather(*(asyncio.wait_for(a, hard_limit) for a in attacks.values()),
                                   return_exceptions=True)
    return {name: ({"error": repr(r)} if isinstance(r, BaseException) else r) for name, r in zip(attacks, results)}


def attacker_main(group: str, doors: Doors, seconds: float, go: Any, stop: Any, out: Any) -> None:
    """Entry of one attacker process: wait for ``go``, attack for ``seconds``, put its tallies on ``out``."""
    out.put((group, "ready"))
    if not go.wait(timeout=120) or stop.is_set():  # never started, or ended before the start
        return
    budget = Budget(time.monotonic() + seconds, stop, os.getppid())
    try:
        result = asyncio.run(_run_group(group, doors, budget))
    except KeyboardInterrupt:
        return
    except Exception as exc:  # noqa: BLE001 - reported with the figures
        result = {"error": repr(exc)}
    out.put((group, result))


@dataclass
class Attackers:
    procs: list[Any]
    groups: tuple[str, ...]
    go: Any
    stop: Any
    out: Any

    @classmethod
    def spawn(cls, doors: Doors, seconds: float) -> Attackers:
        ctx = mp.get_context("spawn")  # fresh interpreters: no event loop or server pipe inherited
        go, stop, out = ctx.Event(), ctx.Event(), ctx.Queue()
        groups = WEB_GROUPS + (DOOR_GROUPS if doors.foxglove_port or doors.mavlink_port else ())
        procs = [ctx.Process(target=attacker_main, args=(g, doors, seconds, go, stop, out), daemon=True,
                             name=f"hostile-{g.replace(' ', '-')}") for g in groups]
        for p in procs:
            p.start()
        return cls(procs, groups, go, stop, out)

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        ready = 0
        while ready < len(self.procs):
            try:
                _, what = self.out.get(timeout=max(0.1, deadline - time.monotonic()))
            except Exception:  # noqa: BLE001 - queue.Empty
                raise SetupError("the attacker processes did not start") from None
            ready += what == "ready"

    def collect(self, timeout_s: float) -> dict[str, Any]:
        results: dict[str, Any] = {}
        missing = set(self.groups)
        deadline = time.monotonic() + timeout_s
        while missing and time.monotonic() < deadline:
            try:
                group, result = self.out.get(timeout=max(0.1, deadline - time.monotonic()))
            except Exception:  # noqa: BLE001 - queue.Empty: a process is stuck or dead
                break
            missing.discard(group)
            results.update(result if isinstance(result, dict) and "error" not in result else {group: result})
        results.update({group: {"error": "no result (stuck or dead)"} for group in missing})
        return results

    def end(self) -> None:
        self.stop.set()
        self.go.set()  # a process still waiting for the start leaves at once
        for p in self.procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()
                p.join(timeout=5)
            if p.is_alive():
                p.kill()
                p.join(timeout=5)


# --- the measuring side ------------------------------------------------------------------

def _flying(frame: dict[str, Any] | None) -> bool:
    """Auto depth engaged and a thruster pushing: an e-stop now is a real transition to zero thrust."""
    if not frame:
        return False
    mode = frame.get("mode") or {}
    thrust = [abs(x) for x in frame.get("thrust_n") or [] if isinstance(x, (int, float))]
    armed = frame.get("armed", True) is not False  # older servers have no ``armed``
    return (armed and mode.get("active") not in (None, "estop") and bool(mode.get("auto_depth"))
            and max(thrust, default=0) > 0.01)


class FrameReader:
    """A telemetry reader in this process: keeps (seq, wall) of each frame and notes the first e-stop frame."""

    def __init__(self, ws_url: str, rate: float) -> None:
        self.url = f"{ws_url}/ws/telemetry?rate={rate:g}"
        self.frames: list[tuple[int, float]] = []
        self.latest: dict[str, Any] | None = None
        self.max_dropped = 0
        self.reconnects = 0
        self.estop_seen = asyncio.Event()
        self.estop_arrival = 0.0
        self._waiting = False

    def expect_estop(self) -> None:
        self.estop_seen.clear()
        self._waiting = True

    def _on_frame(self, text: str | bytes) -> None:
        arrival = time.perf_counter()
        frame = json.loads(text)
        self.latest = frame
        if isinstance(frame.get("seq"), int) and isinstance(frame.get("wall"), (int, float)):
            if len(self.frames) < 1_000_000:
                self.frames.append((frame["seq"], float(frame["wall"])))
        self.max_dropped = max(self.max_dropped, int(frame.get("dropped") or 0))
        if self._waiting and (frame.get("mode") or {}).get("active") == "estop":
            self._waiting = False
            self.estop_arrival = arrival
            self.estop_seen.set()

    async def run(self, stop: asyncio.Event, max_connects: int = 20) -> None:
        for _ in range(max_connects):
            try:
                async with ws_connect(self.url, proxy=None, compression=None, max_size=None, open_timeout=10,
                                      ping_interval=None, close_timeout=1, additional_headers=AUTH) as ws:
                    while not stop.is_set():
                        try:
                            self._on_frame(await asyncio.wait_for(ws.recv(), 0.5))
                        except TimeoutError:
                            continue
                    return
            except (websockets.WebSocketException, OSError, TimeoutError, ValueError):
                self.reconnects += 1
                await asyncio.sleep(0.2)
                if stop.is_set():
                    return

    def gaps_ms(self, since_wall: float, until_wall: float) -> list[float]:
        """Time between consecutive periods (frames of consecutive seq) within the window [ms]."""
        frames = [f for f in self.frames if since_wall <= f[1] <= until_wall]
        return [(b[1] - a[1]) * 1e3 for a, b in zip(frames, frames[1:]) if b[0] == a[0] + 1]


async def get_health(http: httpx.AsyncClient,
                     window_s: float | None = None) -> tuple[dict[str, Any] | None, float, float]:
    """GET /api/health: (answer or None, wall time at the request's midpoint, round trip [s])."""
    params = {"window_s": f"{min(1e5, max(0.001, window_s)):.3f}"} if window_s else None
    t0, w0 = time.perf_counter(), time.time()
    try:
        response = await http.get("/api/health", params=params)
        data = response.json() if response.status_code == 200 else None
    except (httpx.HTTPError, ValueError):
        data = None
    rtt = time.perf_counter() - t0
    return (data if isinstance(data, dict) else None), w0 + rtt / 2, rtt


async def arm(http: httpx.AsyncClient, reader: FrameReader, wait_s: float = 2.0) -> bool:
    """Re-arm (manual) and hold 0.3 m in auto depth; True once a frame shows it flying with thrust."""
    with contextlib.suppress(httpx.HTTPError):
        await http.put("/api/mode", json={"active": "manual"})
        await http.put("/api/setpoint", json={"depth_m": 0.3})
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        if _flying(reader.latest):
            return True
        await asyncio.sleep(0.05)
    return False


async def upload_big_trajectory(http: httpx.AsyncClient) -> dict[str, Any]:
    """POST the 100 000-point trajectory (0.1 s apart, a slow sine between 0.15 and 0.75 m): feasible."""
    points = [{"t_s": round(i * 0.1, 1), "depth_m": round(0.45 + 0.3 * math.sin(2 * math.pi * i * 0.1 / 2000), 5),
               "pitch_rad": 0.0} for i in range(BIG_POINTS)]
    body = json.dumps({"name": "big", "points": points}, separators=(",", ":")).encode()
    t0 = time.perf_counter()
    try:
        response = await http.post("/api/trajectories", content=body, timeout=60.0,
                                   headers={"Content-Type": "application/json"})
        status: int | str = response.status_code
    except httpx.HTTPError as exc:
        status = type(exc).__name__
    return {"status": status, "points": BIG_POINTS, "mb": len(body) / MB, "s": time.perf_counter() - t0}


@dataclass
class EstopSample:
    e2e_ms: float | None  # just before the POST to the first e-stop frame here
    loop_ms: float | None  # the server's own figure
    status: int | str
    flying_before: bool


async def estop_once(http: httpx.AsyncClient, reader: FrameReader, flying: bool) -> EstopSample:
    reader.expect_estop()
    sent = time.perf_counter()
    post = asyncio.create_task(http.post("/api/estop"))
    try:
        await asyncio.wait_for(reader.estop_seen.wait(), 3.0)
        e2e_ms: float | None = (reader.estop_arrival - sent) * 1e3
    except TimeoutError:
        e2e_ms = None
    try:
        status: int | str = (await asyncio.wait_for(post, 5.0)).status_code
    except (httpx.HTTPError, TimeoutError) as exc:
        status = type(exc).__name__
    # Only once the e-stop period was seen is the server's figure this e-stop's, not the last one's.
    health = (await get_health(http))[0] if e2e_ms is not None else None
    return EstopSample(e2e_ms, number(health, "estop_latency_ms"), status, flying)


async def _sample_rss(pid: int, peak: list[float], stop: asyncio.Event) -> None:
    while not stop.is_set():
        rss = tree_rss_mb(pid)
        if rss is not None:
            peak[0] = max(peak[0], rss)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), 0.5)


def estop_times(seconds: float) -> list[float]:
    """When, after the window's start, to e-stop: after a warm-up, every 5 s, with 1 s left to see it."""
    first = min(3.0, seconds / 4)
    return [t for t in (first + k * ESTOP_EVERY_S for k in range(1000)) if t <= seconds - 1.0]


async def _estop_schedule(http: httpx.AsyncClient, reader: FrameReader, start: float,
                          seconds: float) -> list[EstopSample]:
    samples: list[EstopSample] = []
    for at in estop_times(seconds):
        await asyncio.sleep(max(0.0, start + at - time.monotonic()))
        flying = _flying(reader.latest) or await arm(http, reader, wait_s=1.0)
        samples.append(await estop_once(http, reader, flying))
        await arm(http, reader, wait_s=0.0)  # flying again well before the next one
    await asyncio.sleep(max(0.0, start + seconds - time.monotonic()))
    return samples


def udp_drops(port: int) -> int | None:
    """Datagrams the kernel dropped at the UDP socket bound to 127.0.0.1:``port`` (its receive buffer full)."""
    want = f"{socket.htonl(0x7F000001):08X}:{port:04X}"  # /proc/net/udp's address as the kernel stores it
    try:
        lines = Path("/proc/net/udp").read_text().splitlines()[1:]
    except OSError:
        return None
    for line in lines:
        cols = line.split()
        if len(cols) >= 13 and cols[1] == want:
            return int(cols[-1])
    return None


async def foxglove_check(port: int, timeout_s: float = 5.0) -> dict[str, Any]:
    """A fresh Foxglove client under attack: connect, subscribe to everything, time to the first /vehicle/state."""
    t0 = time.perf_counter()
    try:
        async with asyncio.timeout(timeout_s), _foxglove_client(port) as ws:
            topics: dict[int, str] = {}
            while True:
                message = await ws.recv()
                if isinstance(message, str):
                    await _subscribe_on_advertise(ws, message, topics)
                elif message[:1] == b"\x01" and topics.get(struct.unpack_from("<I", message, 1)[0]) == "/vehicle/state":
                    return {"first_state_ms": (time.perf_counter() - t0) * 1e3}
    except (websockets.WebSocketException, OSError, TimeoutError, ValueError) as exc:
        return {"first_state_ms": None, "error": type(exc).__name__}


def mavlink_check(port: int, timeout_s: float = 5.0) -> dict[str, Any]:
    """A fresh unsigned ground station under attack: HEARTBEATs every 0.5 s, time to the first HEARTBEAT back."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.1)
    t0 = next_beat = time.perf_counter()
    try:
        while time.perf_counter() - t0 < timeout_s:
            if time.perf_counter() >= next_beat:
                sock.sendto(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav), (HOST, port))
                next_beat += 0.5
            try:
                data = sock.recv(65535)
                messages = mav.parse_buffer(data) or []
            except (TimeoutError, OSError):
                continue
            except Exception:  # noqa: BLE001 - pymavlink's MAVError on a datagram it cannot parse
                continue
            if any(m.get_type() == "HEARTBEAT" for m in messages):
                return {"answered_ms": (time.perf_counter() - t0) * 1e3}
        return {"answered_ms": None}
    finally:
        sock.close()


async def _door_checks(doors: Doors, at: float) -> dict[str, Any]:
    """Halfway through the attack: does each extra door still serve a newcomer?"""
    await asyncio.sleep(max(0.0, at - time.monotonic()))
    out: dict[str, Any] = {}
    if doors.foxglove_port:
        out["foxglove"] = await foxglove_check(doors.foxglove_port)
    if doors.mavlink_port:
        out["mavlink"] = await asyncio.to_thread(mavlink_check, doors.mavlink_port)
    return out


@dataclass
class Window:
    """The attack window as this process saw it."""

    h0: dict[str, Any] | None
    h1: dict[str, Any] | None
    wall0: float
    wall1: float
    rtt_s: float
    estops: list[EstopSample]
    udp_drops: tuple[int | None, int | None] = (None, None)  # at the MAVLink socket, before and after
    checks: dict[str, Any] = field(default_factory=dict)  # the doors' newcomers, halfway


async def _attack_window(http: httpx.AsyncClient, estop_reader: FrameReader, attackers: Attackers,
                         seconds: float, doors: Doors) -> Window:
    drops0 = udp_drops(doors.mavlink_port) if doors.mavlink_port else None
    attackers.go.set()
    start = time.monotonic()
    checks = asyncio.create_task(_door_checks(doors, start + seconds / 2))
    h0, wall0, rtt0 = await get_health(http)
    estops = await _estop_schedule(http, estop_reader, start, seconds)
    h1, wall1, rtt1 = await get_health(http, window_s=time.time() - wall0)
    drops1 = udp_drops(doors.mavlink_port) if doors.mavlink_port else None
    return Window(h0, h1, wall0, wall1, rtt0 + rtt1, estops, (drops0, drops1), await checks)


async def _set_up(http: httpx.AsyncClient, estop_reader: FrameReader) -> dict[str, Any]:
    if (await get_health(http))[0] is None:
        raise SetupError("GET /api/health does not answer")
    upload = await upload_big_trajectory(http)
    if not await arm(http, estop_reader, wait_s=5.0):
        raise SetupError("the vehicle does not fly after PUT /api/mode and PUT /api/setpoint")
    await asyncio.sleep(WARMUP_S)
    return upload


async def measure(server: Server, attackers: Attackers, doors: Doors, seconds: float) -> dict[str, Any]:
    stop = asyncio.Event()
    ws_url = server.url.replace("http", "ws", 1)
    gap_reader, estop_reader = FrameReader(ws_url, 50.0), FrameReader(ws_url, 50.0)
    tasks = [asyncio.create_task(r.run(stop)) for r in (gap_reader, estop_reader)]
    pid = server.proc.pid
    try:
        async with http_client(server.url, AUTH, timeout=5.0) as http:
            upload = await _set_up(http, estop_reader)
            rss_before, load_before = tree_rss_mb(pid), os.getloadavg()
            peak = [rss_before or 0.0]
            tasks.append(asyncio.create_task(_sample_rss(pid, peak, stop)))
            window = await _attack_window(http, estop_reader, attackers, seconds, doors)
            load_after = os.getloadavg()
            attackers.stop.set()
            attacks = await asyncio.to_thread(attackers.collect, 40.0)
            await asyncio.sleep(1.0)  # let the server settle after the attackers left
            rss_after = tree_rss_mb(pid)
    finally:
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)
    return figures(server_window=window, gap_reader=gap_reader, estop_reader=estop_reader, seconds=seconds,
                   upload=upload, rss=(rss_before, peak[0], rss_after), load=(load_before, load_after),
                   attacks=attacks, doors=doors)


# --- figures, targets, report ------------------------------------------------------------

def _beyond(gap_ms: float | None, period_ms: float | None) -> float | None:
    """How much longer than the nominal period a gap is [ms] (what the gap targets bound)."""
    return None if gap_ms is None or period_ms is None else max(0.0, gap_ms - period_ms)


def _gap_figures(h1: dict[str, Any] | None, frame_gaps: list[float], period_ms: float | None) -> dict[str, Any]:
    """Tick gaps (time between period starts): the server's, else those the telemetry frames show."""
    server = number(h1, "gap_p99_ms") is not None or number(h1, "gap_max_ms") is not None
    p99 = number(h1, "gap_p99_ms") if server else percentile(frame_gaps, 99)
    worst = number(h1, "gap_max_ms") if server else max(frame_gaps, default=None)
    return {"gap_source": "server" if server else "telemetry frames", "gap_p99_ms": p99, "gap_max_ms": worst,
            "gap_beyond_p99_ms": _beyond(p99, period_ms), "gap_beyond_max_ms": _beyond(worst, period_ms),
            "frames_gap_p99_ms": percentile(frame_gaps, 99), "frames_gap_max_ms": max(frame_gaps, default=None),
            "frames_gap_samples": len(frame_gaps)}


def _refused(w: Window) -> dict[str, int] | None:
    """Requests the server says it refused before reading their body, during the window (by status)."""
    r0, r1 = (w.h0 or {}).get("refused"), (w.h1 or {}).get("refused")
    if not isinstance(r1, dict):
        return None
    r0 = r0 if isinstance(r0, dict) else {}
    return {str(k): int(v) - int(r0.get(k, 0)) for k, v in r1.items() if isinstance(v, int)}


def _loop_figures(w: Window, gap_reader: FrameReader) -> dict[str, Any]:
    period_s, scale = number(w.h0, "period_s"), number(w.h0, "time_scale") or 1.0
    period_wall = period_s / scale if period_s else None
    s0, s1 = number(w.h0, "steps"), number(w.h1, "steps")
    ids = [(h or {}).get("instance_id") for h in (w.h0, w.h1)]
    restarted = None not in ids and ids[0] != ids[1]  # steps of two instances do not subtract
    elapsed = w.wall1 - w.wall0
    due = elapsed / period_wall if period_wall else None
    run = s1 - s0 if s0 is not None and s1 is not None and not restarted else None
    return {
        "period_wall_ms": period_wall * 1e3 if period_wall else None, "window_s": elapsed,
        "periods_run": run, "periods_due": due,
        "periods_pct": 100 * run / due if run is not None and due else None,
        "periods_uncertainty": w.rtt_s / 2 / period_wall if period_wall else None,
        "overruns": (number(w.h1, "overruns") or 0) - (number(w.h0, "overruns") or 0) if w.h1 and w.h0 else None,
        "jitter_p50_ms": number(w.h1, "jitter_p50_ms"), "jitter_p99_ms": number(w.h1, "jitter_p99_ms"),
        **_gap_figures(w.h1, gap_reader.gaps_ms(w.wall0, w.wall1), period_wall * 1e3 if period_wall else None),
        "reader_max_dropped": gap_reader.max_dropped,
        "server_status": (w.h1 or {}).get("status"), "server_refused": _refused(w),
        "server_instance_ids": ids, "server_restarted": restarted,
    }


def _estop_figures(estops: list[EstopSample]) -> dict[str, Any]:
    e2e = [s.e2e_ms for s in estops if s.e2e_ms is not None]
    loop = [s.loop_ms for s in estops if s.loop_ms is not None]
    return {"estops": len(estops), "estop_seen": len(e2e),
            "estop_flying_before": sum(s.flying_before for s in estops),
            "estop_status": dict(Counter(str(s.status) for s in estops)),
            "estop_loop_max_ms": max(loop, default=None), "estop_loop_median_ms": median(loop),
            "estop_e2e_max_ms": max(e2e, default=None), "estop_e2e_median_ms": median(e2e),
            "estop_samples": [asdict(s) for s in estops]}


def _mavlink_endpoint(health: dict[str, Any] | None) -> dict[str, Any]:
    endpoints = (health or {}).get("mavlink") or []
    return endpoints[0] if endpoints and isinstance(endpoints[0], dict) else {}


def _door_figures(w: Window, doors: Doors) -> dict[str, Any]:
    """The extra doors' own view: the MAVLink endpoint's counters over the window, the kernel's drops, the checks."""
    e0, e1 = _mavlink_endpoint(w.h0), _mavlink_endpoint(w.h1)
    counters = {k: v - int(e0.get(k, 0)) for k, v in e1.items()
                if isinstance(v, int) and not isinstance(v, bool)}
    d0, d1 = w.udp_drops
    return {"foxglove_port": doors.foxglove_port, "mavlink_port": doors.mavlink_port,
            "mavlink_endpoint": counters, "mavlink_peers_after": len(e1.get("peers") or []),
            "mavlink_kernel_drops": d1 - d0 if d0 is not None and d1 is not None else None, "checks": w.checks}


def figures(*, server_window: Window, gap_reader: FrameReader, estop_reader: FrameReader, seconds: float,
            upload: dict[str, Any], rss: tuple[float | None, float, float | None],
            load: tuple[tuple[float, float, float], tuple[float, float, float]], attacks: dict[str, Any],
            doors: Doors) -> dict[str, Any]:
    before, peak, after = rss
    out: dict[str, Any] = {"seconds": seconds, **_loop_figures(server_window, gap_reader),
                           **_estop_figures(server_window.estops),
                           "rss_before_mb": before, "rss_peak_mb": peak, "rss_after_mb": after,
                           "rss_growth_mb": after - before if before is not None and after is not None else None,
                           "load_before": list(load[0]), "load_after": list(load[1]), "cpus": os.cpu_count(),
                           "upload": upload, "estop_reader_reconnects": estop_reader.reconnects,
                           "attacks": attacks}
    if doors.foxglove_port or doors.mavlink_port:
        out["doors"] = _door_figures(server_window, doors)
    out["targets"] = targets(out)
    return out


def _verdict(ok: bool | None) -> str:
    return "n/a" if ok is None else ("PASS" if ok else "FAIL")


def targets(f: dict[str, Any]) -> dict[str, str]:
    def known(*keys: str) -> bool:
        return all(f.get(k) is not None for k in keys)

    return {
        "periods": _verdict(f["periods_pct"] >= TARGET_PERIODS_PCT if known("periods_pct") else None),
        "gap": _verdict(f["gap_beyond_p99_ms"] < TARGET_GAP_P99_MS and f["gap_beyond_max_ms"] < TARGET_GAP_MAX_MS
                        if known("gap_beyond_p99_ms", "gap_beyond_max_ms") else None),
        "estop_loop": _verdict(f["estop_loop_max_ms"] < f["period_wall_ms"]
                               if known("estop_loop_max_ms", "period_wall_ms") else None),
        # An e-stop not seen within 3 s fails the target whatever the others did.
        "estop_e2e": _verdict(None if not f["estops"] else f["estop_seen"] == f["estops"]
                              and f["estop_e2e_max_ms"] < TARGET_ESTOP_E2E_MS),
        "rss": _verdict(f["rss_growth_mb"] < TARGET_RSS_GROWTH_MB if known("rss_growth_mb") else None),
    }


def _counts(counts: dict[str, int] | None) -> str:
    if not counts:
        return "{}"
    return "{" + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1])) + "}"


def _tally_line(name: str, t: dict[str, Any], indent: str = "    ") -> str:
    if "counts" not in t:
        return f"{indent}{name}: {t.get('error', 'no result')}"
    n = sum(v for k, v in t["counts"].items() if k not in ("closed", "kept open"))
    return (f"{indent}{name}: {n} {_counts(t['counts'])}, p50 {fmt(t.get('p50_ms'), '.0f')} ms, "
            f"max {fmt(t.get('max_ms'), '.0f')} ms")


def _attack_lines(attacks: dict[str, Any], processes: int) -> list[str]:
    lines = [f"  attackers ({processes} processes):"]
    bodies = attacks.get("big bodies", {})
    lines.append(f"    big bodies without the token (20-50 MB, {fmt(bodies.get('sent_mb_mean'))} MB sent on "
                 "average before the answer or the close):")
    lines += [_tally_line(k, v, " " * 6) for k, v in bodies.items() if isinstance(v, dict)]
    gets = attacks.get("big GETs", {})
    lines.append(_tally_line(f"big GETs ({fmt(gets.get('points'), '.0f')} points, "
                             f"{fmt(gets.get('mb_per_answer'))} MB each)", gets))
    lines.append(_tally_line("validation flood", attacks.get("validation flood", {})))
    slow = attacks.get("slow connections", {})
    lines.append("    slow connections (a byte every 2 s; times: how long each was let hang on):")
    lines += [_tally_line(k, v, " " * 6) for k, v in slow.items() if isinstance(v, dict)]
    stalled = attacks.get("stalled WebSockets", {})
    lines.append(f"    stalled WebSockets (never read): {_counts(stalled.get('counts', stalled))}")
    reading = dict(attacks.get("reading WebSockets", {}))
    lines.append(f"    reading WebSockets: {reading.pop('connected', 0)} connections, {reading.pop('frames', 0)} "
                 f"frames, max dropped {reading.pop('max_dropped', 0)}, other {_counts(reading)}")
    return lines


def report(f: dict[str, Any]) -> str:
    t = f["targets"]
    lb, la = f["load_before"], f["load_after"]
    up = f["upload"]
    lines = [
        f"hostile load: acrov serve --rate {f['rate_hz']:g}"
        f"{' --foxglove-port 0 --mavlink udpin:' + HOST + ':0' if f.get('doors') else ''} "
        f"(period {fmt(f['period_wall_ms'])} ms), "
        f"{f['window_s']:.1f} s of attack "
        f"on {HOST}; {f['cpus']} CPUs, load {lb[0]:.2f} {lb[1]:.2f} {lb[2]:.2f} before, "
        f"{la[0]:.2f} {la[1]:.2f} {la[2]:.2f} after",
        f"  set-up: {up['points']}-point trajectory ({up['mb']:.1f} MB JSON) uploaded with the token: {up['status']} "
        f"in {up['s']:.2f} s",
        f"  periods run / due:           {fmt(f['periods_run'], '.0f')} / {fmt(f['periods_due'], '.1f')} "
        f"({fmt(f['periods_pct'])} %, +-{fmt(f['periods_uncertainty'])} periods from the health round trips; "
        f"{fmt(f['overruns'], '.0f')} overruns{'; the server RESTARTED' if f['server_restarted'] else ''})   "
        f"{t['periods']} (>= {TARGET_PERIODS_PCT:g} %)",
        f"  tick gap beyond the period:  p99 {fmt(f['gap_beyond_p99_ms'])} ms, max {fmt(f['gap_beyond_max_ms'])} ms "
        f"(gaps p99 {fmt(f['gap_p99_ms'])} ms, max {fmt(f['gap_max_ms'])} ms) [source: {f['gap_source']}]   "
        f"{t['gap']} (p99 < {TARGET_GAP_P99_MS:g} ms, max < {TARGET_GAP_MAX_MS:g} ms)",
        f"    seen by a 50 Hz telemetry reader here: gaps p99 {fmt(f['frames_gap_p99_ms'])} ms, max "
        f"{fmt(f['frames_gap_max_ms'])} ms over {f['frames_gap_samples']} (it dropped {f['reader_max_dropped']}); "
        f"server jitter p50 {fmt(f['jitter_p50_ms'], '.2f')} ms, p99 {fmt(f['jitter_p99_ms'], '.2f')} ms",
        f"  E-STOP inside the loop:      max {fmt(f['estop_loop_max_ms'])} ms, median "
        f"{fmt(f['estop_loop_median_ms'])} ms   {t['estop_loop']} (< 1 period)",
        f"  E-STOP end to end:           max {fmt(f['estop_e2e_max_ms'])} ms, median {fmt(f['estop_e2e_median_ms'])} ms"
        f" ({f['estop_seen']} of {f['estops']} seen, {f['estop_flying_before']} flying with thrust before, "
        f"answers {_counts(f['estop_status'])})   {t['estop_e2e']} (< {TARGET_ESTOP_E2E_MS:g} ms)",
        f"  server RSS:                  {fmt(f['rss_before_mb'])} MB before, {fmt(f['rss_peak_mb'])} MB peak, "
        f"{fmt(f['rss_after_mb'])} MB after (growth {fmt(f['rss_growth_mb'])} MB)   {t['rss']} "
        f"(< {TARGET_RSS_GROWTH_MB:g} MB)",
        f"  server's own view:           status {f['server_status'] or 'n/a'}, refused before the body during the "
        f"window {'n/a' if f['server_refused'] is None else _counts(f['server_refused'])}",
        f"  server's log (stderr):       {fmt(f.get('server_stderr_mb'), '.1f')} MB; warnings and errors by logger "
        f"{_counts(f.get('server_log'))}",
    ]
    doors = f.get("doors")
    processes = len(WEB_GROUPS) + (len(DOOR_GROUPS) if doors else 0)
    return "\n".join(lines + _attack_lines(f["attacks"], processes) + (_door_lines(f["attacks"], doors) if doors else []))


def _door_lines(attacks: dict[str, Any], doors: dict[str, Any]) -> list[str]:
    """What the Foxglove and MAVLink attackers did and were answered (--doors all)."""
    checks = doors.get("checks", {})
    fox, mav = checks.get("foxglove", {}), checks.get("mavlink", {})
    stalled = attacks.get("stalled Foxglove clients", {})
    reading = dict(attacks.get("reading Foxglove clients", {}))
    lines = [f"    Foxglove server (ws://{HOST}:{doors['foxglove_port']}, {FOXGLOVE_PROTOCOL}):",
             f"      stalled clients (raw sockets, 4 kB receive buffer, subscribed to every channel, then never "
             f"read): {_counts(stalled.get('counts', stalled))}",
             f"      reading clients (websockets, subscribed to every channel): {reading.pop('connected', 0)} "
             f"connections, {reading.pop('messages', 0)} messages ({reading.pop('bytes', 0) / MB:.1f} MB); "
             f"/vehicle/state log-time gap max {reading.pop('state_gap_max_ms', 'n/a')} ms, "
             f"{reading.pop('state_lost', 'n/a')} periods missing; other {_counts(reading)}",
             _tally_line("churn (connect, subscribe, first message, close or abort; times: to the first message)",
                         attacks.get("Foxglove churn", {}), " " * 6),
             "      garbage (times: to the answer or the close; MB: the most sent before it):"]
    for name, t in (attacks.get("Foxglove garbage") or {}).items():
        if isinstance(t, dict):
            lines.append(_tally_line(name, t, " " * 8) + f", sent up to {fmt(t.get('sent_mb_max'))} MB")
    junk = attacks.get("Foxglove junk flood", {})
    lines.append(_tally_line(f"junk flood (1 client sending 1-byte text frames that are not JSON, reconnecting; "
                             f"{fmt(junk.get('frames'), '.0f')} frames; times: how long each connection lasted)",
                             junk, " " * 6))
    lines.append(f"      a newcomer halfway through: first /vehicle/state after {fmt(fox.get('first_state_ms'), '.0f')} ms"
                 + (f" ({fox['error']})" if fox.get("error") else ""))
    e = doors.get("mavlink_endpoint", {})
    flood = attacks.get("MAVLink flood", {})
    lines += [f"    MAVLink endpoint (udpin:{HOST}:{doors['mavlink_port']}): flood from 1 process for "
              f"{fmt(flood.get('seconds'))} s (benchmarks/mavlink_flood.py's: 60 kB random datagrams, 100 unsigned "
              "COMMAND_LONGs a datagram, heartbeats signed with a wrong key; 16 source ports)"
              + (f"; {flood['error']}" if "error" in flood else ""),
              f"      the endpoint read {e.get('bytes_in', 0) / MB:.1f} MB, parsed {e.get('bytes_parsed', 0) / MB:.2f} MB"
              f", {e.get('messages_in', 0)} messages, {e.get('bad_data', 0)} bad data, {e.get('dropped_over_budget', 0)}"
              f" over budget, {e.get('dropped_peers', 0)} peers refused, {e.get('unsigned_writes', 0)} unsigned "
              f"commands ignored, {e.get('bad_signatures', 0)} bad signatures; the kernel dropped "
              f"{fmt(doors.get('mavlink_kernel_drops'), '.0f')} datagrams at its socket",
              f"      a newcomer halfway through (unsigned HEARTBEATs every 0.5 s): answered after "
              f"{fmt(mav.get('answered_ms'), '.0f')} ms"]
    return lines


def server_log(path: Path) -> Counter[str]:
    """The server's warnings and errors by logger (``acrov serve`` logs ``time LEVEL logger: message``)."""
    out: Counter[str] = Counter()
    with contextlib.suppress(OSError):
        for line in path.read_text(errors="replace").splitlines():
            parts = line.split(" ", 4)
            if len(parts) >= 4 and parts[2] in ("WARNING", "ERROR", "CRITICAL"):
                out[f"{parts[2]} {parts[3].rstrip(':')}"] += 1
    return out


def start_camera(spec: str) -> tuple[subprocess.Popen[str], str]:
    """``acrov camera-test`` at WxH@FPS on loop-back; the process and its MJPEG URL."""
    size, _, fps = spec.partition("@")
    exe = Path(sys.executable).with_name("acrov")
    proc = subprocess.Popen([str(exe) if exe.exists() else "acrov", "camera-test", "--port", "0", "--size", size,
                             "--fps", fps or "15"], stdout=subprocess.PIPE, text=True, preexec_fn=_die_with_parent)
    assert proc.stdout is not None
    m = re.search(r"MJPEG (http://\S+/stream)", proc.stdout.readline())
    if not m:
        proc.kill()
        raise SetupError("acrov camera-test did not start")
    return proc, m.group(1)


def run(seconds: float, rate: float, *, doors: str = "web", camera: str | None = None) -> dict[str, Any]:
    log_lines: Counter[str] = Counter()
    cam = start_camera(camera) if camera else None
    try:
        result = _run(seconds, rate, doors, log_lines, camera_url=cam[1] if cam else None)
    finally:
        if cam is not None:
            cam[0].kill()
            cam[0].wait()
    stderr_mb = log_lines.pop("stderr bytes", 0) / MB
    return {**result, "server_log": dict(log_lines), "server_stderr_mb": stderr_mb}


def _camera_figures(url: str) -> dict[str, Any] | None:
    """The camera recorder's figures from GET /api/health (None without a camera)."""
    try:
        return httpx.get(f"{url}/api/health", timeout=10).json().get("camera")
    except (httpx.HTTPError, ValueError):
        return None


def _run(seconds: float, rate: float, doors: str, log_lines: Counter[str], *,
         camera_url: str | None = None) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="acrov-hostile-") as tmp:
        server = start_server(rate, Path(tmp), doors=doors == "all", camera_url=camera_url)
        attackers: Attackers | None = None
        try:
            where = Doors(server.url, server.port, server.foxglove_port, server.mavlink_port, period_ms=1e3 / rate)
            attackers = Attackers.spawn(where, seconds)
            attackers.wait_ready()
            cam0, t0 = _camera_figures(server.url), time.monotonic()
            measured = asyncio.run(measure(server, attackers, where, seconds))
            cam1, t1 = _camera_figures(server.url), time.monotonic()
            camera: dict[str, Any] | None = None
            if cam0 and cam1:
                cpu = (cam1.get("reader_cpu_s") or 0.0) - (cam0.get("reader_cpu_s") or 0.0)
                camera = {"state": cam1["state"], "frames": cam1["frames"] - cam0["frames"],
                          "fps": (cam1["frames"] - cam0["frames"]) / (t1 - t0),
                          "recorder_cpu_share": cpu / (t1 - t0), "latency_p50_ms": cam1["latency_p50_ms"],
                          "latency_p99_ms": cam1["latency_p99_ms"], "errors": cam1["errors"]}
            return {"rate_hz": rate, "door_mode": doors, "camera": camera, **measured}
        finally:
            if attackers is not None:
                attackers.end()
            stop_server(server.proc)
            log_lines.update(server_log(server.stderr_path))
            with contextlib.suppress(OSError):
                log_lines["stderr bytes"] = server.stderr_path.stat().st_size


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="length of the attack [s] (default 30)")
    parser.add_argument("--rate", type=float, default=10.0, help="the server's control rate [Hz] (default 10)")
    parser.add_argument("--doors", choices=("web", "all"), default="web",
                        help="web: the REST and WebSocket attacks (default; the figures of docs/server.md); all: "
                             "also the live Foxglove server (--foxglove-port 0) and a MAVLink endpoint "
                             "(--mavlink udpin:127.0.0.1:0), attacked from three more processes")
    parser.add_argument("--camera", default=None, metavar="WxH@FPS",
                        help="also a camera recorded by the server (acrov camera-test, e.g. 1280x720@15): prints the "
                             "recorder's CPU share and its capture latency")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    args = parser.parse_args(argv)
    if not 1.0 <= args.seconds <= 3600:
        parser.error("--seconds must be within [1, 3600]")
    signal.signal(signal.SIGTERM, _interrupt)  # clean up on a plain kill too, as on Ctrl-C
    try:
        f = run(args.seconds, args.rate, doors=args.doors, camera=args.camera)
    except SetupError as exc:
        print(f"hostile_load: set-up failed: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hostile_load: interrupted (the server and the attackers were stopped)", file=sys.stderr)
        return 130
    print(json.dumps(jsonable(f)) if args.json else report(f))
    cam = f.get("camera")
    if cam and not args.json:
        print(f"camera {args.camera}: {cam['state']}, {cam['frames']} frames recorded in the window "
              f"({cam['fps']:.1f} fps); the camera thread's CPU {cam['recorder_cpu_share'] * 100:.1f} % of a core; "
              f"capture-to-recorder latency p50 {cam['latency_p50_ms']:.1f} ms, p99 {cam['latency_p99_ms']:.1f} ms; "
              f"{cam['errors']} errors")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
