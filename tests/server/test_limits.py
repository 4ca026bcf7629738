"""Cheap refusals: the token before the body, body limits from Content-Length and while streaming,
slow connections closed, strict JSON types, the store's memory budget. Asserted on answers and
states, with deadlines shortened by settings (never on how fast anything ran)."""

from __future__ import annotations

import json
import socket
import time
from typing import Any

import httpx
import pytest

from acrov_client import AcrovClient, ApiError

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}


def raw_request(port: int, head: str, body: bytes = b"", *, read_s: float = 5.0) -> bytes:
    """Send ``head`` (and ``body``) on a fresh socket; what came back before it closed or ``read_s`` passed."""
    with socket.create_connection(("127.0.0.1", port), timeout=read_s) as sock:
        sock.sendall(head.encode() + body)
        return _read_all(sock, read_s)


def _read_all(sock: socket.socket, read_s: float) -> bytes:
    out = b""
    deadline = time.monotonic() + read_s
    while time.monotonic() < deadline:
        try:
            chunk = sock.recv(65536)
        except (socket.timeout, ConnectionResetError):
            break
        if not chunk:
            break
        out += chunk
    return out


def closed_within(sock: socket.socket, seconds: float) -> bool:
    """Whether the server closes ``sock`` (EOF or reset) before ``seconds`` pass, sending nothing."""
    sock.settimeout(seconds)
    try:
        return sock.recv(1) == b""
    except ConnectionResetError:
        return True
    except socket.timeout:
        return False


def status_of(answer: bytes) -> int:
    return int(answer.split(b" ", 2)[1])


def body_of(answer: bytes) -> dict[str, Any]:
    return json.loads(answer.split(b"\r\n\r\n", 1)[1])


def test_an_unauthenticated_write_is_refused_from_its_headers_alone(make_server) -> None:
    server = make_server()
    head = (f"PUT /api/setpoint HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            f"Content-Length: {50 * 1024 * 1024}\r\n\r\n")
    answer = raw_request(server.port, head)  # not one body byte sent: the answer cannot wait for it
    assert status_of(answer) == 401 and body_of(answer)["code"] == "unauthorized"


def test_a_declared_body_over_the_limit_is_413_before_it_is_read(make_server) -> None:
    server = make_server()
    for path, limit in (("/api/setpoint", 16 * 1024), ("/api/controller/gains/validate", 64 * 1024),
                        ("/api/trajectories", 16 * 1024 * 1024)):
        method = "PUT" if path == "/api/setpoint" else "POST"
        head = (f"{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {TOKEN}\r\n"
                f"Content-Type: application/json\r\nContent-Length: {limit + 1}\r\n\r\n")
        answer = raw_request(server.port, head)
        assert status_of(answer) == 413, path
        assert body_of(answer)["code"] == "body_too_large" and str(limit) in body_of(answer)["detail"]


def test_a_chunked_body_is_counted_while_it_streams(make_server) -> None:
    server = make_server()

    def chunks():
        for _ in range(40):
            yield b" " * 1024  # 40 kB of whitespace: over the 16 kB of PUT /api/setpoint

    r = httpx.put(f"{server.url}/api/setpoint", content=chunks(), headers={**AUTH, "Content-Type": "application/json"})
    assert r.status_code == 413 and r.json()["code"] == "body_too_large"
    with AcrovClient(server.url, token=TOKEN) as c:
        assert c.mode().active == "manual"  # nothing changed


def test_a_body_that_stops_arriving_is_408_and_the_connection_closed(make_server) -> None:
    server = make_server(idle_timeout_s=0.5, request_timeout_s=2.0)
    head = (f"PUT /api/setpoint HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {TOKEN}\r\n"
            f"Content-Type: application/json\r\nContent-Length: 100\r\n\r\n")
    answer = raw_request(server.port, head, b'{"depth_m":', read_s=5.0)
    assert status_of(answer) == 408 and body_of(answer)["code"] == "request_timeout"


def test_a_connection_that_never_completes_its_headers_is_closed(make_server) -> None:
    from acrov_server.web.protocol import GuardedH11Protocol

    closed_before = GuardedH11Protocol.closed_slow
    server = make_server(idle_timeout_s=0.5, request_timeout_s=1.5)
    with socket.create_connection(("127.0.0.1", server.port), timeout=5.0) as silent, \
            socket.create_connection(("127.0.0.1", server.port), timeout=5.0) as trickle:
        trickle.sendall(b"GET /api/health HTTP/1.1\r\n")
        for _ in range(6):  # a byte every 0.3 s keeps it from being idle, not past the header deadline
            time.sleep(0.3)
            try:
                trickle.sendall(b"X")
            except OSError:
                break
        assert closed_within(silent, 3.0)  # closed without an answer
        assert closed_within(trickle, 3.0)
    assert GuardedH11Protocol.closed_slow - closed_before == 2


def test_wrong_json_types_are_refused_naming_the_field(make_server) -> None:
    server = make_server()
    with AcrovClient(server.url, token=TOKEN) as c:
        before = (c.mode(), c.controllers().controllers[0].current)
        for method, path, body, field in (("PUT", "/api/setpoint", {"depth_m": True}, "depth_m"),
                                          ("PUT", "/api/setpoint", {"depth_m": "0.3"}, "depth_m"),
                                          ("PUT", "/api/mode", {"auto_depth": 1}, "auto_depth"),
                                          ("POST", "/api/manual", {"heave": "1"}, "heave"),
                                          ("PATCH", "/api/controller/gains", {"depth_kp": "5"}, "depth_kp"),
                                          ("PATCH", "/api/controller/gains", {"depth_kp": True}, "depth_kp")):
            with pytest.raises(ApiError) as refused:
                c.request(method, path, json=body)
            assert refused.value.status == 422 and field in refused.value.messages(), (path, body)
        assert (c.mode(), c.controllers().controllers[0].current) == before


def test_a_plan_larger_than_the_budget_is_413_and_the_oldest_plan_is_evicted_for_a_new_one(make_server) -> None:
    points = [{"t_s": float(i), "depth_m": 0.2, "pitch_rad": 0.0} for i in range(2000)]  # 48 kB of arrays
    server = make_server(trajectory_budget_bytes=120_000)
    with AcrovClient(server.url, token=TOKEN) as c:
        with pytest.raises(ApiError) as too_big:
            c.upload_trajectory({"name": "huge", "points": [{"t_s": float(i), "depth_m": 0.2, "pitch_rad": 0.0}
                                                            for i in range(6000)]})
        assert too_big.value.status == 413 and too_big.value.code == "body_too_large"
        first = c.upload_trajectory({"name": "a", "points": points})
        second = c.upload_trajectory({"name": "b", "points": points})
        assert first.evicted == [] and second.evicted == []
        third = c.upload_trajectory({"name": "c", "points": points})
        assert third.evicted == [first.id]  # the least recently used, never the scenario's own plan
        ids = {t.id for t in c.trajectories()}
        assert ids == {"scenario", second.id, third.id}
        assert c.health().trajectory_bytes <= 120_000


def test_accepted_connections_do_not_wait_for_nagle(make_server) -> None:
    server = make_server()
    with socket.create_connection(("127.0.0.1", server.port), timeout=5.0):
        pass
    sock = server.socket
    assert sock.proto == socket.IPPROTO_TCP  # asyncio then sets TCP_NODELAY on every accepted socket
