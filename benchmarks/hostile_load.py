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
  and CPU count, PASS/FAIL per target, and what the attackers did and were answered.

Run: ``.venv/bin/python benchmarks/hostile_load.py [--seconds 30] [--json]`` (about the attack
time plus 10 s). Exit code 0 after printing whatever the figures; 2 when the set-up fails.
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


def start_server(rate: float, runs: Path) -> Server:
    exe = Path(sys.executable).with_name("acrov")
    cmd = [str(exe) if exe.exists() else "acrov", "serve", "--host", HOST, "--port", "0", "--viser-port", "0",
           "--rate", f"{rate:g}", "--runs", str(runs)]
    stderr_path = runs / "server.stderr"
    with stderr_path.open("w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True,
                                env={**os.environ, "ACROV_TOKEN": TOKEN}, preexec_fn=_die_with_parent)
    assert proc.stdout is not None
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        m = re.search(r"console:\s+http://([^/:]+):(\d+)/", line)
        if m:
            if m.group(1) != HOST:
                stop_server(proc)
                raise SetupError(f"the server listens on {m.group(1)}, not on {HOST}")
            threading.Thread(target=_drain, args=(proc.stdout,), daemon=True).start()
            return Server(proc, f"http://{HOST}:{m.group(2)}", int(m.group(2)), stderr_path)
        if not line and proc.poll() is not None:
            break
    stop_server(proc)
    server = Server(proc, "", 0, stderr_path)
    raise SetupError(f"the server did not start ({server.last_error() or 'no message'})")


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
    tally = Tally()
    writers: list[asyncio.StreamWriter] = []
    for result in await asyncio.gather(*(_stalled_ws(port, rate) for _ in range(clients)), return_exceptions=True):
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


# --- attacker processes ------------------------------------------------------------------

def _group_attacks(group: str, url: str, port: int, budget: Budget) -> dict[str, Awaitable[dict[str, Any]]]:
    if group == "bodies":
        return {"big bodies": attack_big_bodies(port, budget), "big GETs": attack_big_gets(url, budget)}
    if group == "flood":
        return {"validation flood": attack_validation(url, budget), "slow connections": attack_slow(port, budget)}
    return {"stalled WebSockets": attack_stalled_ws(port, budget),
            "reading WebSockets": attack_reading_ws(port, budget)}


async def _run_group(group: str, url: str, port: int, budget: Budget) -> dict[str, Any]:
    attacks = _group_attacks(group, url, port, budget)
    hard_limit = budget.left() + 20.0  # what a stuck attack gets after the budget ends
    results = await asyncio.gather(*(asyncio.wait_for(a, hard_limit) for a in attacks.values()),
                                   return_exceptions=True)
    return {name: ({"error": repr(r)} if isinstance(r, BaseException) else r) for name, r in zip(attacks, results)}


def attacker_main(group: str, url: str, port: int, seconds: float, go: Any, stop: Any, out: Any) -> None:
    """Entry of one attacker process: wait for ``go``, attack for ``seconds``, put its tallies on ``out``."""
    out.put((group, "ready"))
    if not go.wait(timeout=120) or stop.is_set():  # never started, or ended before the start
        return
    budget = Budget(time.monotonic() + seconds, stop, os.getppid())
    try:
        result = asyncio.run(_run_group(group, url, port, budget))
    except KeyboardInterrupt:
        return
    except Exception as exc:  # noqa: BLE001 - reported with the figures
        result = {"error": repr(exc)}
    out.put((group, result))


GROUPS = ("bodies", "flood", "websockets")


@dataclass
class Attackers:
    procs: list[Any]
    go: Any
    stop: Any
    out: Any

    @classmethod
    def spawn(cls, url: str, port: int, seconds: float) -> Attackers:
        ctx = mp.get_context("spawn")  # fresh interpreters: no event loop or server pipe inherited
        go, stop, out = ctx.Event(), ctx.Event(), ctx.Queue()
        procs = [ctx.Process(target=attacker_main, args=(g, url, port, seconds, go, stop, out), daemon=True,
                             name=f"hostile-{g}") for g in GROUPS]
        for p in procs:
            p.start()
        return cls(procs, go, stop, out)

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
        missing = set(GROUPS)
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


@dataclass
class Window:
    """The attack window as this process saw it."""

    h0: dict[str, Any] | None
    h1: dict[str, Any] | None
    wall0: float
    wall1: float
    rtt_s: float
    estops: list[EstopSample]


async def _attack_window(http: httpx.AsyncClient, estop_reader: FrameReader, attackers: Attackers,
                         seconds: float) -> Window:
    attackers.go.set()
    start = time.monotonic()
    h0, wall0, rtt0 = await get_health(http)
    estops = await _estop_schedule(http, estop_reader, start, seconds)
    h1, wall1, rtt1 = await get_health(http, window_s=time.time() - wall0)
    return Window(h0, h1, wall0, wall1, rtt0 + rtt1, estops)


async def _set_up(http: httpx.AsyncClient, estop_reader: FrameReader) -> dict[str, Any]:
    if (await get_health(http))[0] is None:
        raise SetupError("GET /api/health does not answer")
    upload = await upload_big_trajectory(http)
    if not await arm(http, estop_reader, wait_s=5.0):
        raise SetupError("the vehicle does not fly after PUT /api/mode and PUT /api/setpoint")
    await asyncio.sleep(WARMUP_S)
    return upload


async def measure(server: Server, attackers: Attackers, seconds: float) -> dict[str, Any]:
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
            window = await _attack_window(http, estop_reader, attackers, seconds)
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
                   attacks=attacks)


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


def figures(*, server_window: Window, gap_reader: FrameReader, estop_reader: FrameReader, seconds: float,
            upload: dict[str, Any], rss: tuple[float | None, float, float | None],
            load: tuple[tuple[float, float, float], tuple[float, float, float]], attacks: dict[str, Any]
            ) -> dict[str, Any]:
    before, peak, after = rss
    out: dict[str, Any] = {"seconds": seconds, **_loop_figures(server_window, gap_reader),
                           **_estop_figures(server_window.estops),
                           "rss_before_mb": before, "rss_peak_mb": peak, "rss_after_mb": after,
                           "rss_growth_mb": after - before if before is not None and after is not None else None,
                           "load_before": list(load[0]), "load_after": list(load[1]), "cpus": os.cpu_count(),
                           "upload": upload, "estop_reader_reconnects": estop_reader.reconnects,
                           "attacks": attacks}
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


def _attack_lines(attacks: dict[str, Any]) -> list[str]:
    lines = ["  attackers (3 processes):"]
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
        f"hostile load: acrov serve --rate {f['rate_hz']:g} (period {fmt(f['period_wall_ms'])} ms), "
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
    ]
    return "\n".join(lines + _attack_lines(f["attacks"]))


def run(seconds: float, rate: float) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="acrov-hostile-") as tmp:
        server = start_server(rate, Path(tmp))
        attackers: Attackers | None = None
        try:
            attackers = Attackers.spawn(server.url, server.port, seconds)
            attackers.wait_ready()
            return {"rate_hz": rate, **asyncio.run(measure(server, attackers, seconds))}
        finally:
            if attackers is not None:
                attackers.end()
            stop_server(server.proc)


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="length of the attack [s] (default 30)")
    parser.add_argument("--rate", type=float, default=10.0, help="the server's control rate [Hz] (default 10)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    args = parser.parse_args(argv)
    if not 1.0 <= args.seconds <= 3600:
        parser.error("--seconds must be within [1, 3600]")
    signal.signal(signal.SIGTERM, _interrupt)  # clean up on a plain kill too, as on Ctrl-C
    try:
        f = run(args.seconds, args.rate)
    except SetupError as exc:
        print(f"hostile_load: set-up failed: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hostile_load: interrupted (the server and the attackers were stopped)", file=sys.stderr)
        return 130
    print(json.dumps(jsonable(f)) if args.json else report(f))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
