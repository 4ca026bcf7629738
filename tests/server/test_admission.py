"""Issue 27: no source can crowd out E-STOP: connections, requests in flight and sockets bounded per source
address and pool, slow headers closed, and commands (E-STOP first) over the console's open WebSocket.

The attacker is 127.0.0.2, the pilot 127.0.0.1 (both loop-back). Counts and order only: no timing asserted.
"""

from __future__ import annotations

import json
import socket
import time
from contextlib import ExitStack
from typing import Any, Iterator

import httpx
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect
from websockets.sync.connection import Connection

from acrov_client import AcrovClient

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
ATTACKER = "127.0.0.2"


def from_attacker(port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind((ATTACKER, 0))
    sock.settimeout(5.0)
    sock.connect(("127.0.0.1", port))
    return sock


def closed_by_server(sock: socket.socket, timeout_s: float = 5.0) -> bool:
    sock.settimeout(timeout_s)
    try:
        return sock.recv(1024) == b""
    except (ConnectionResetError, BrokenPipeError):
        return True
    except socket.timeout:
        return False


def ws(server: Any, *, source: str | None = None, headers: dict[str, str] | None = None,
       query: str = "?rate=20") -> ClientConnection:
    url = f"ws://127.0.0.1:{server.port}/ws/telemetry{query}"
    sock = from_attacker(server.port) if source == ATTACKER else None
    return connect(url, open_timeout=5, proxy=None, sock=sock, additional_headers=headers)


def reply(conn: Connection, request_id: Any, timeout_s: float = 10.0) -> dict[str, Any]:
    """The reply to ``request_id`` (frames before it are skipped)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        message = json.loads(conn.recv(timeout=timeout_s))
        if message.get("reply") == request_id:
            return message
    raise AssertionError(f"no reply to {request_id!r}")


def close_code(conn: Connection, timeout_s: float = 8.0) -> int | None:
    try:
        while True:
            conn.recv(timeout=timeout_s)
    except ConnectionClosed as closed:
        return closed.rcvd.code if closed.rcvd else None


def read_answer(sock: socket.socket) -> bytes:
    """One whole answer (headers and Content-Length bytes of body)."""
    data = b""
    while b"\r\n\r\n" not in data:
        data += sock.recv(4096)
    head, _, body = data.partition(b"\r\n\r\n")
    length = next((int(line.split(b":")[1]) for line in head.split(b"\r\n") if line.lower().startswith(b"content-length")), 0)
    while len(body) < length:
        body += sock.recv(4096)
    return head + b"\r\n\r\n" + body


def admission(server: Any) -> dict[str, Any]:
    data: dict[str, Any] = httpx.get(f"{server.url}/api/health", headers=AUTH).json()["admission"]
    return data


@pytest.fixture
def server(make_server):
    return make_server(connections_per_source=8, anon_requests_per_source=3, anon_sockets_per_source=2,
                       header_timeout_s=1.0, idle_timeout_s=30.0)


def test_one_source_holds_at_most_its_share_of_connections_and_estop_still_answers(server) -> None:
    with ExitStack() as stack:
        held = [stack.enter_context(from_attacker(server.port)) for _ in range(8)]
        held[0].sendall(b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")  # the 8 are open and served
        assert held[0].recv(12).startswith(b"HTTP/1.1 200")
        extra = stack.enter_context(from_attacker(server.port))
        assert closed_by_server(extra)  # the ninth: closed before a byte is read
        with AcrovClient(server.url, token=TOKEN) as pilot:  # another address is not affected
            assert pilot.estop().active == "estop"
        view = admission(server)
        assert view["refused"].get("connections_per_source", 0) >= 1
        assert view["limits"]["connections_per_source"] == 8


def test_headers_that_trickle_past_the_header_deadline_are_closed_and_counted(server) -> None:
    with from_attacker(server.port) as trickle:
        trickle.sendall(b"GET /api/health HTTP/1.1\r\n")
        closed = False
        for _ in range(40):  # a byte every 0.1 s: never idle (30 s), but the headers never complete
            time.sleep(0.1)
            try:
                trickle.sendall(b"X")
            except OSError:
                closed = True
                break
        assert closed or closed_by_server(trickle)
    assert admission(server)["refused"].get("header_timeout", 0) >= 1


def test_unauthenticated_requests_in_flight_have_a_pool_that_token_holders_do_not_share(server) -> None:
    head = (b"POST /api/controller/gains/validate HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: application/json\r\nContent-Length: 100\r\n\r\n{")  # a body that never completes
    with ExitStack() as stack:
        slow = [stack.enter_context(from_attacker(server.port)) for _ in range(3)]
        for sock in slow:
            sock.sendall(head)
        time.sleep(0.3)  # let the three reach the route
        with from_attacker(server.port) as fourth:
            fourth.sendall(b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            answer = read_answer(fourth)
        assert answer.startswith(b"HTTP/1.1 503") and b'"busy"' in answer
        assert httpx.get(f"{server.url}/api/health").status_code == 200  # the pilot's address: its own share
        with from_attacker(server.port) as with_token:  # the attacker's address, with the token: the token pool
            with_token.sendall(f"POST /api/estop HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {TOKEN}\r\n"
                               "Content-Length: 0\r\n\r\n".encode())
            assert read_answer(with_token).startswith(b"HTTP/1.1 200")
    assert admission(server)["refused"].get("anon_requests_per_source", 0) >= 1


def test_unauthenticated_sockets_are_bounded_per_source_and_one_over_must_present_the_token(server) -> None:
    with ExitStack() as stack:
        for _ in range(2):
            conn = stack.enter_context(ws(server, source=ATTACKER))
            assert "seq" in json.loads(conn.recv(timeout=5))
        over = stack.enter_context(ws(server, source=ATTACKER))
        over.send(json.dumps({"token": None}))
        assert close_code(over) == 1013
        with ws(server, source=ATTACKER) as authenticated:
            authenticated.send(json.dumps({"token": TOKEN}))
            assert "seq" in json.loads(authenticated.recv(timeout=5))
        with ws(server) as pilot:  # the pilot's address
            assert "seq" in json.loads(pilot.recv(timeout=5))
    assert admission(server)["refused"].get("anon_sockets_per_source", 0) >= 1


def test_a_bad_rate_is_closed_with_1008_after_the_handshake(server) -> None:
    for query in ("?rate=abc", "?rate=0", "?rate=nan", "?rate=1e9"):
        with ws(server, query=query) as conn:
            assert close_code(conn) == 1008, query


def test_commands_over_the_socket_are_the_rest_routes_with_the_sockets_token(server) -> None:
    with ws(server) as conn:
        conn.send(json.dumps({"id": 1, "method": "POST", "path": "/api/estop"}))
        assert reply(conn, 1)["status"] == 401  # no token yet
        conn.send(json.dumps({"token": TOKEN}))
        conn.send(json.dumps({"id": 2, "method": "POST", "path": "/api/estop"}))
        answer = reply(conn, 2)
        assert answer["status"] == 200 and answer["body"]["active"] == "estop"
        assert httpx.get(f"{server.url}/api/mode").json()["active"] == "estop"  # read your writes
        conn.send(json.dumps({"id": "m", "method": "PUT", "path": "/api/mode", "body": {"active": "manual"}}))
        assert reply(conn, "m")["body"]["armed"] is True
        conn.send(json.dumps({"id": 3, "method": "PUT", "path": "/api/setpoint", "body": {"depth_m": "0.5"}}))
        refused = reply(conn, 3)
        assert refused["status"] == 422 and refused["body"]["code"] == "invalid_input"
        conn.send(json.dumps({"id": 4, "method": "TRACE", "path": "/api/mode"}))
        assert reply(conn, 4)["status"] == 422
        conn.send(json.dumps({"id": 5, "method": "GET", "path": "/docs"}))
        assert reply(conn, 5)["status"] == 422
        with AcrovClient(server.url, token=TOKEN) as other:  # a lease held elsewhere: the socket's command is 409
            other.acquire_lease("other")
            conn.send(json.dumps({"id": 6, "method": "POST", "path": "/api/disarm"}))
            assert reply(conn, 6)["body"]["code"] == "lease_required"
            conn.send(json.dumps({"id": 7, "method": "POST", "path": "/api/estop"}))  # E-STOP never needs it
            assert reply(conn, 7)["status"] == 200


def test_estop_over_the_open_socket_works_while_another_source_holds_every_slot_it_may(server) -> None:
    with ws(server, headers=AUTH) as console, ExitStack() as stack:
        for _ in range(8):  # every connection 127.0.0.2 may have, each sending half a header
            sock = stack.enter_context(from_attacker(server.port))
            sock.sendall(b"GET /api/health HTTP/1.1\r\nHo")
        for i in range(5):
            console.send(json.dumps({"id": i, "method": "POST", "path": "/api/estop"}))
            assert reply(console, i)["status"] == 200


def test_a_wrong_method_on_an_api_path_is_405_with_that_paths_allow_even_with_the_console_mounted(make_server) -> None:
    from acrov_server.settings import FRONTEND_DIR

    server = make_server(frontend_dir=FRONTEND_DIR)
    for method, path, allow in (("OPTIONS", "/api/estop", "POST"), ("DELETE", "/api/mode", "GET, HEAD, PUT"),
                                ("OPTIONS", "/api/trajectories/abc", "DELETE, GET, HEAD"),
                                # named as they are: their own methods, not also those of /api/trajectories/{id}
                                ("OPTIONS", "/api/trajectories/stop", "POST"),
                                ("OPTIONS", "/api/trajectories/dam-scan", "POST")):
        answer = httpx.request(method, f"{server.url}{path}", timeout=60)
        assert answer.status_code == 405 and answer.headers["allow"] == allow, (method, path, answer.headers)
        assert answer.json()["code"] == "method_not_allowed"
    assert httpx.get(f"{server.url}/api/nothing-here").json()["code"] == "not_found"
    assert httpx.get(f"{server.url}/").status_code == 200  # the console still served


def test_the_consoles_files_have_a_pool_of_their_own() -> None:
    from acrov_server.web.admission import Admission, AdmissionLimits, is_console_file

    # What a page load is (files outside /api/, GET or HEAD) and what it is not.
    assert is_console_file({"method": "GET", "path": "/js/main.js"}) and is_console_file({"method": "HEAD", "path": "/"})
    assert not is_console_file({"method": "GET", "path": "/api/health"})
    assert not is_console_file({"method": "POST", "path": "/js/main.js"})
    gate = Admission(AdmissionLimits(anon_requests_per_source=2, page_requests_per_source=3, page_requests_total=4))
    assert [gate.start_request("a", authenticated=False, estop=False) for _ in range(3)] == [
        None, None, "anon_requests_per_source"]  # the reads' pool full...
    assert [gate.start_page_request("a") for _ in range(4)] == [None, None, None, "page_requests_per_source"]
    assert gate.start_page_request("b") is None and gate.start_page_request("c") == "page_requests_total"
    gate.end_page_request("a")
    assert gate.start_page_request("c") is None  # a slot given back is a slot taken again
    assert gate.view()["page_requests"] == 4 and gate.view()["anon_requests"] == 2


def test_a_page_load_is_not_refused_while_the_sources_reads_are_all_in_flight(make_server) -> None:
    from acrov_server.settings import FRONTEND_DIR

    server = make_server(frontend_dir=FRONTEND_DIR, anon_requests_per_source=2, header_timeout_s=5.0)
    head = (b"POST /api/controller/gains/validate HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: application/json\r\nContent-Length: 100\r\n\r\n{")  # a body that never completes
    with ExitStack() as stack:
        for sock in [stack.enter_context(from_attacker(server.port)) for _ in range(2)]:
            sock.sendall(head)
        time.sleep(0.3)  # let the two reach the route
        for path in ("/", "/js/main.js", "/js/api.js", "/css/console.css"):
            with from_attacker(server.port) as reader:
                reader.sendall(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".encode())
                assert read_answer(reader).startswith(b"HTTP/1.1 200"), path
        with from_attacker(server.port) as api_read:  # while an API read is still the reads' pool's
            api_read.sendall(b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            assert read_answer(api_read).startswith(b"HTTP/1.1 503")
