"""Slot exhaustion (issue 27): can one source crowd the pilot out? ``--doors slots``.

Four families, one after the other, each for ``--seconds``, from an attacker process whose
every socket is bound to 127.0.0.2 while the pilot (this process) is 127.0.0.1 (both loop-back):

- ``slow headers``: 530 connections sending a request's headers one byte every 2.5 s (each
  reopened when the server closes it);
- ``slow bodies``: 530 connections with complete headers of ``POST
  /api/controller/gains/validate`` (open to readers) and ``Content-Length: 1000``, the body a
  byte every 2.5 s;
- ``non-reading websockets``: 515 ``/ws/telemetry`` handshakes without the token, never read;
- ``validator flood``: 64 clients posting random gains to the validator as fast as answered.

Meanwhile the pilot keeps the console's telemetry WebSocket open (with the token) and, every
second: re-arms over it, then sends an E-STOP over it (latency: sent to its reply, which the
server sends once the period that applied it is published), then an E-STOP over a new REST
connection (sent to the answer), then a gain edit (``PATCH /api/controller/gains``, kept-alive
connection, sent to the answer). Reported per family: both E-STOP latencies (p50, max), the
periods run against the wall clock, the gain edit's latency and the share of the pilot's
requests answered (any answer but a 503 or a failed connection), and what the attacker got.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import multiprocessing as mp
import os
import random
import socket
import time
from collections import Counter
from typing import Any

import httpx
from websockets.asyncio.client import connect as ws_connect

from .common import AUTH, HOST, TOKEN, Budget, Server, SetupError, fmt, percentile

__all__ = ["FAMILIES", "ATTACKER", "attack_slots", "slot_attacker_main", "measure_slots", "slot_lines",
           "slot_targets", "TARGET_WS_ESTOP_PERIODS", "TARGET_REST_ESTOP_MS", "TARGET_ANSWERED_PCT"]

ATTACKER = "127.0.0.2"
FAMILIES = ("slow headers", "slow bodies", "non-reading websockets", "validator flood")
TRICKLE_S = 2.5
TARGET_WS_ESTOP_PERIODS = 1.0  # E-STOP over the open socket: answered within one period
TARGET_REST_ESTOP_MS = 300.0
TARGET_ANSWERED_PCT = 100.0
TARGET_PERIODS_PCT = 99.0


# --- the attacker (its own process, every socket from 127.0.0.2) ---------------------------------
async def _open_from_attacker(port: int) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
    return await asyncio.wait_for(asyncio.open_connection(HOST, port, local_addr=(ATTACKER, 0)), timeout=5.0)


async def _trickler(port: int, head: bytes, rest: bytes, budget: Budget, stats: Counter[str]) -> None:
    """One slot held as long as the server lets it: ``head`` at once, then ``rest`` a byte every 2.5 s."""
    while budget.running():
        try:
            reader, writer = await _open_from_attacker(port)
        except (OSError, asyncio.TimeoutError):
            stats["connect failed"] += 1
            await budget.sleep(0.5)
            continue
        stats["opened"] += 1
        try:
            writer.write(head)
            for byte in rest:
                await writer.drain()
                await budget.sleep(TRICKLE_S)
                if not budget.running() or reader.at_eof():
                    break
                writer.write(bytes([byte]))
            data = await asyncio.wait_for(reader.read(64), timeout=0.1) if budget.running() else b""
            stats["closed by server" if not data else "answered"] += 1
        except (OSError, asyncio.TimeoutError, asyncio.IncompleteReadError):
            stats["closed by server"] += 1
        finally:
            writer.close()
        await budget.sleep(0.1)


async def _silent_ws(port: int, budget: Budget, stats: Counter[str]) -> None:
    """One telemetry socket without the token that never reads (its receive buffer shrunk)."""
    upgrade = (f"GET /ws/telemetry?rate=50 HTTP/1.1\r\nHost: {HOST}:{port}\r\nUpgrade: websocket\r\n"
               "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
               "Sec-WebSocket-Version: 13\r\n\r\n").encode()
    while budget.running():
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.setblocking(False)
        try:
            sock.bind((ATTACKER, 0))
            await asyncio.wait_for(asyncio.get_running_loop().sock_connect(sock, (HOST, port)), timeout=5.0)
            await asyncio.get_running_loop().sock_sendall(sock, upgrade)
        except (OSError, asyncio.TimeoutError):
            stats["connect failed"] += 1
            sock.close()
            await budget.sleep(0.5)
            continue
        stats["opened"] += 1
        while budget.running():  # never reads: look every second whether the server closed it
            await budget.sleep(1.0)
            try:
                if sock.recv(1, socket.MSG_PEEK) == b"":
                    break
            except BlockingIOError:
                continue
            except OSError:
                break
        stats["closed by server" if budget.running() else "held to the end"] += 1
        sock.close()


async def _validator(url: str, budget: Budget, stats: Counter[str]) -> None:
    transport = httpx.AsyncHTTPTransport(local_address=ATTACKER)
    async with httpx.AsyncClient(base_url=url, transport=transport, timeout=10.0) as http:
        while budget.running():
            try:
                r = await http.post("/api/controller/gains/validate", json={"depth_kp": random.uniform(1.0, 20.0)})
                stats[str(r.status_code)] += 1
                if r.status_code == 503:
                    await budget.sleep(0.01)
            except httpx.HTTPError as exc:
                stats[type(exc).__name__] += 1
                await budget.sleep(0.05)


async def attack_slots(family: str, url: str, port: int, budget: Budget) -> dict[str, Any]:
    stats: Counter[str] = Counter()
    if family == "slow headers":
        head = f"GET /api/health HTTP/1.1\r\nHost: {HOST}\r\n".encode()
        tasks = [_trickler(port, b"G", head[1:] + b"X-Slow: " + b"a" * 40, budget, stats) for _ in range(530)]
    elif family == "slow bodies":
        head = (f"POST /api/controller/gains/validate HTTP/1.1\r\nHost: {HOST}\r\nContent-Type: application/json\r\n"
                "Content-Length: 1000\r\n\r\n").encode()
        tasks = [_trickler(port, head, b" " * 60, budget, stats) for _ in range(530)]
    elif family == "non-reading websockets":
        tasks = [_silent_ws(port, budget, stats) for _ in range(515)]
    elif family == "validator flood":
        tasks = [_validator(url, budget, stats) for _ in range(64)]
    else:
        raise ValueError(family)
    await asyncio.gather(*tasks, return_exceptions=True)
    return dict(stats)


def slot_attacker_main(family: str, url: str, port: int, seconds: float, go: Any, stop: Any, out: Any) -> None:
    """Entry of the attacker process of one family."""
    out.put("ready")
    if not go.wait(timeout=120) or stop.is_set():
        return
    budget = Budget(time.monotonic() + seconds, stop, os.getppid())
    try:
        out.put(asyncio.run(attack_slots(family, url, port, budget)))
    except Exception as exc:  # noqa: BLE001 - reported with the figures
        out.put({"error": repr(exc)})


# --- the pilot (this process, 127.0.0.1) ----------------------------------------------------------
class _Console:
    """The console's telemetry socket with the token: frames read, commands sent and their replies matched."""

    def __init__(self, ws: Any) -> None:
        self.ws = ws
        self.replies: dict[int, asyncio.Future[dict[str, Any]]] = {}
        self.next_id = 1
        self.frames = 0

    async def read(self) -> None:
        async for message in self.ws:
            data = json.loads(message)
            if "reply" in data:
                future = self.replies.pop(data["reply"], None)
                if future is not None and not future.done():
                    future.set_result(data)
            else:
                self.frames += 1

    async def command(self, method: str, path: str, body: Any = None, timeout_s: float = 5.0) -> dict[str, Any]:
        request_id, self.next_id = self.next_id, self.next_id + 1
        future: asyncio.Future[dict[str, Any]] = asyncio.get_running_loop().create_future()
        self.replies[request_id] = future
        message: dict[str, Any] = {"id": request_id, "method": method, "path": path}
        if body is not None:
            message["body"] = body
        await self.ws.send(json.dumps(message))
        return await asyncio.wait_for(future, timeout=timeout_s)


async def _health(url: str) -> dict[str, Any] | None:
    try:
        async with httpx.AsyncClient(base_url=url, headers=AUTH, timeout=10.0) as http:
            r = await http.get("/api/health")
            data: dict[str, Any] = r.json()
            return data
    except (httpx.HTTPError, ValueError):
        return None


async def _pilot(url: str, seconds: float) -> dict[str, Any]:
    ws_ms: list[float] = []
    rest_ms: list[float] = []
    gain_ms: list[float] = []
    pilot: Counter[str] = Counter()
    ws_url = url.replace("http", "ws", 1) + "/ws/telemetry?rate=20"
    before = await _health(url)
    t_before = time.monotonic()  # the two health answers bound the steps counted
    t_start = time.monotonic()
    async with ws_connect(ws_url, additional_headers=AUTH, proxy=None, max_size=2**22) as ws, \
            httpx.AsyncClient(base_url=url, headers=AUTH, timeout=10.0) as kept:
        console = _Console(ws)
        reading = asyncio.create_task(console.read())
        try:
            deadline = t_start + seconds
            while time.monotonic() < deadline:
                await _one_round(url, console, kept, ws_ms, rest_ms, gain_ms, pilot)
                await asyncio.sleep(max(0.0, 1.0 - (time.monotonic() - t_start) % 1.0))
        finally:
            reading.cancel()
            with contextlib.suppress(BaseException):
                await reading
    after = await _health(url)
    elapsed = time.monotonic() - t_before
    return {"ws_estop_ms": ws_ms, "rest_estop_ms": rest_ms, "gain_ms": gain_ms, "pilot": dict(pilot),
            "elapsed_s": elapsed, "health_before": before, "health_after": after}


async def _one_round(url: str, console: _Console, kept: httpx.AsyncClient, ws_ms: list[float],
                     rest_ms: list[float], gain_ms: list[float], pilot: Counter[str]) -> None:
    def count(kind: str, status: int | None) -> None:
        answered = status is not None and status != 503
        pilot[f"{kind} {'answered' if answered else 'unanswered'}"] += 1

    try:
        rearm = await console.command("PUT", "/api/mode", {"active": "manual"})
        count("ws rearm", rearm["status"])
    except (asyncio.TimeoutError, OSError, Exception):  # noqa: BLE001 - counted
        count("ws rearm", None)
    await asyncio.sleep(0.2)
    t0 = time.perf_counter()
    try:
        reply = await console.command("POST", "/api/estop")
        ws_ms.append((time.perf_counter() - t0) * 1e3)
        count("ws estop", reply["status"])
    except (asyncio.TimeoutError, OSError, Exception):  # noqa: BLE001 - counted
        count("ws estop", None)
    t0 = time.perf_counter()
    try:
        async with httpx.AsyncClient(base_url=url, headers=AUTH, timeout=5.0) as fresh:  # a new connection
            r = await fresh.post("/api/estop")
        rest_ms.append((time.perf_counter() - t0) * 1e3)
        count("rest estop", r.status_code)
    except httpx.HTTPError:
        count("rest estop", None)
    t0 = time.perf_counter()
    try:
        r = await kept.patch("/api/controller/gains", json={"depth_kp": round(random.uniform(4.0, 6.0), 3)})
        gain_ms.append((time.perf_counter() - t0) * 1e3)
        count("gain edit", r.status_code)
    except httpx.HTTPError:
        count("gain edit", None)


def measure_slots(server: Server, seconds: float, rate: float) -> dict[str, Any]:
    """Each family in turn: attacker process started, pilot measured for ``seconds``, attacker stopped."""
    ctx = mp.get_context("spawn")
    out: dict[str, Any] = {"period_ms": 1e3 / rate, "families": {}, "load_before": os.getloadavg()[0]}
    with httpx.Client(base_url=server.url, headers=AUTH, timeout=60.0) as http:  # the worker pool warmed up
        http.post("/api/controller/gains/validate", json={"depth_kp": 5.0})
    for family in ("baseline", *FAMILIES):
        proc = None
        go, stop, queue = ctx.Event(), ctx.Event(), ctx.Queue()
        if family != "baseline":
            proc = ctx.Process(target=slot_attacker_main, args=(family, server.url, server.port, seconds + 3.0,
                                                                go, stop, queue), daemon=True)
            proc.start()
            try:
                if queue.get(timeout=60) != "ready":
                    raise SetupError("the slot attacker did not start")
            except Exception:  # noqa: BLE001 - queue.Empty
                raise SetupError("the slot attacker did not start") from None
            go.set()
            time.sleep(3.0)  # let it fill what it can before the pilot measures
        figures = asyncio.run(_pilot(server.url, seconds))
        attacker: dict[str, Any] = {}
        if proc is not None:
            stop.set()
            with contextlib.suppress(Exception):
                attacker = queue.get(timeout=30)
            proc.join(timeout=10)
            if proc.is_alive():
                proc.kill()
        out["families"][family] = {**_summary(figures, rate), "attacker": attacker}
        time.sleep(1.0)  # the server closes what the attacker left
    out["load_after"] = os.getloadavg()[0]
    return out


def _summary(f: dict[str, Any], rate: float) -> dict[str, Any]:
    before, after = f["health_before"] or {}, f["health_after"] or {}
    steps = (after.get("steps") or 0) - (before.get("steps") or 0)
    due = f["elapsed_s"] * rate
    pilot: dict[str, int] = f["pilot"]
    answered = sum(n for k, n in pilot.items() if k.endswith(" answered"))
    asked = sum(pilot.values())
    return {"ws_estop_p50_ms": percentile(f["ws_estop_ms"], 50), "ws_estop_max_ms": max(f["ws_estop_ms"], default=None),
            "rest_estop_p50_ms": percentile(f["rest_estop_ms"], 50),
            "rest_estop_max_ms": max(f["rest_estop_ms"], default=None),
            "gain_p50_ms": percentile(f["gain_ms"], 50), "gain_max_ms": max(f["gain_ms"], default=None),
            "estops": len(f["ws_estop_ms"]) + len(f["rest_estop_ms"]), "pilot": pilot,
            "answered_pct": 100.0 * answered / asked if asked else None, "steps": steps, "due": due,
            "periods_pct": 100.0 * steps / due if due else None,
            "admission_refused": (after.get("admission") or {}).get("refused")}


def slot_targets(family: dict[str, Any], period_ms: float) -> dict[str, bool | None]:
    def at_most(value: float | None, bound: float) -> bool | None:
        return None if value is None else value <= bound

    pct = family.get("periods_pct")
    answered = family.get("answered_pct")
    return {"ws_estop": at_most(family.get("ws_estop_max_ms"), TARGET_WS_ESTOP_PERIODS * period_ms),
            "rest_estop": at_most(family.get("rest_estop_max_ms"), TARGET_REST_ESTOP_MS),
            "answered": None if answered is None else answered >= TARGET_ANSWERED_PCT,
            "periods": None if pct is None else pct >= TARGET_PERIODS_PCT}


def slot_lines(f: dict[str, Any]) -> list[str]:
    period = f["period_ms"]
    verdict = {True: "PASS", False: "FAIL", None: "n/a"}
    lines = [f"slot exhaustion from {ATTACKER} (pilot 127.0.0.1), period {period:.0f} ms; targets: E-STOP over the "
             f"socket <= 1 period, over a new REST connection <= {TARGET_REST_ESTOP_MS:.0f} ms, "
             f"{TARGET_ANSWERED_PCT:.0f} % of the pilot's requests answered, periods >= {TARGET_PERIODS_PCT:.0f} %; "
             f"load average {f['load_before']:.1f} before, {f['load_after']:.1f} after, {os.cpu_count()} CPUs"]
    for name, fam in f["families"].items():
        t = slot_targets(fam, period)
        lines += [f"  {name}:",
                  f"    E-STOP over the console's WebSocket: p50 {fmt(fam['ws_estop_p50_ms'])} ms, max "
                  f"{fmt(fam['ws_estop_max_ms'])} ms [{verdict[t['ws_estop']]}]; over a new REST connection: p50 "
                  f"{fmt(fam['rest_estop_p50_ms'])} ms, max {fmt(fam['rest_estop_max_ms'])} ms "
                  f"[{verdict[t['rest_estop']]}]",
                  f"    gain edit (PATCH, the pilot): p50 {fmt(fam['gain_p50_ms'])} ms, max {fmt(fam['gain_max_ms'])} ms; "
                  f"pilot's requests answered {fmt(fam['answered_pct'])} % [{verdict[t['answered']]}] "
                  f"({', '.join(f'{k} {v}' for k, v in sorted(fam['pilot'].items()))})",
                  f"    periods {fam['steps']} / {fam['due']:.1f} = {fmt(fam['periods_pct'])} % "
                  f"[{verdict[t['periods']]}]; attacker: {fam['attacker'] or '-'}; server refused: "
                  f"{fam['admission_refused'] or '-'}"]
    return lines
