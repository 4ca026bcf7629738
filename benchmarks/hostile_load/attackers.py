"""The attacker families (each a coroutine over a Budget) and the processes that run them."""

from __future__ import annotations

import asyncio
import base64
import contextlib
import json
import multiprocessing as mp
import os
import random
import socket
import statistics
import struct
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Awaitable, Callable, Iterator

import httpx
import websockets
from websockets.asyncio.client import connect as ws_connect

from .common import Budget, HOST, MB, SetupError, TOKEN, Tally, http_client, retry_after_s

__all__ = ['Attack', 'Attackers', 'DOOR_GROUPS', 'Doors', 'FOXGLOVE_PROTOCOL', 'Outcome', 'WEB_GROUPS', 'attack_big_bodies', 'attack_big_gets', 'attack_foxglove_churn', 'attack_foxglove_garbage', 'attack_foxglove_junk_flood', 'attack_foxglove_readers', 'attack_reading_ws', 'attack_slow', 'attack_stalled_ws', 'attack_validation', 'attacker_main', 'big_body', 'hold_stalled', 'mavlink_flood', 'read_ws_frame', 'slow_connection', 'ws_frame']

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
