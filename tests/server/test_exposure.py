"""Who can reach the server: Host and Origin checks, reads on a network bind, the token's length."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import httpx
import pytest
from pydantic import ValidationError
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from acrov_server.serve_cli import exposure_warnings
from acrov_server.settings import Settings

from .conftest import TOKEN, settings_for

AUTH = {"Authorization": f"Bearer {TOKEN}"}


def ws_url(server, path: str = "/ws/telemetry?rate=50") -> str:
    return f"ws://127.0.0.1:{server.port}{path}"


def close_code(url: str, first: str | None = None, **kwargs) -> int | None:
    """The close code the server sends before any frame (None: a frame came)."""
    with connect(url, open_timeout=5, proxy=None, **kwargs) as ws:
        if first is not None:
            ws.send(first)
        try:
            ws.recv(timeout=8)
        except ConnectionClosed as closed:
            return closed.rcvd.code if closed.rcvd else None
    return None


def first_frame(url: str, first: str | None = None, **kwargs) -> dict[str, Any]:
    with connect(url, open_timeout=5, proxy=None, **kwargs) as ws:
        if first is not None:
            ws.send(first)
        return json.loads(ws.recv(timeout=8))


def test_a_foreign_host_header_is_refused_and_an_allowed_one_is_served(make_server) -> None:
    server = make_server(allowed_hosts=("rov.local",))
    evil = httpx.get(f"{server.url}/api/health", headers={"Host": "evil.example"})
    assert evil.status_code == 400 and evil.json()["code"] == "host_not_allowed"
    for host in ("rov.local:8000", f"127.0.0.1:{server.port}", "localhost", "[::1]:8000"):
        assert httpx.get(f"{server.url}/api/health", headers={"Host": host}).status_code == 200, host


def test_a_websocket_from_a_foreign_origin_is_closed_with_1008(make_server) -> None:
    server = make_server()
    url = ws_url(server)
    assert close_code(url, origin="http://evil.example") == 1008
    assert first_frame(url)["seq"] > 0  # scripts send no Origin
    assert first_frame(url, origin=f"http://127.0.0.1:{server.port}")["seq"] > 0  # the console's own page


def test_on_a_network_bind_reads_and_telemetry_need_the_token(make_server) -> None:
    server = make_server(host="0.0.0.0")  # listens on every interface; the test talks to it on loop-back only
    base = f"http://127.0.0.1:{server.port}"
    refused = httpx.get(f"{base}/api/health")
    assert refused.status_code == 401 and refused.json()["code"] == "unauthorized"
    assert httpx.get(f"{base}/api/health", headers=AUTH).status_code == 200
    url = ws_url(server)
    assert close_code(url, first=json.dumps({"token": "wrong-token-0123456789"})) == 1008
    assert first_frame(url, json.dumps({"token": TOKEN}))["seq"] > 0  # the console: token in the first message
    assert first_frame(url, additional_headers=AUTH)["seq"] > 0  # scripts: the header


def test_public_reads_leave_reads_open_on_a_network_bind(make_server) -> None:
    server = make_server(host="0.0.0.0", public_reads=True)
    assert httpx.get(f"http://127.0.0.1:{server.port}/api/health").status_code == 200
    assert first_frame(ws_url(server))["seq"] > 0


def test_the_scene_stays_on_loopback_unless_reads_are_public(tmp_path: Path) -> None:
    assert settings_for(tmp_path, host="0.0.0.0").scene_host == "127.0.0.1"
    assert settings_for(tmp_path, host="0.0.0.0", public_reads=True).scene_host == "0.0.0.0"
    assert settings_for(tmp_path).scene_host == "127.0.0.1"


def test_a_network_bind_prints_what_is_exposed(tmp_path: Path) -> None:
    assert exposure_warnings(settings_for(tmp_path)) == []
    closed = " ".join(exposure_warnings(settings_for(tmp_path, host="0.0.0.0")))
    assert "other machines can reach" in closed and "need the token too" in closed
    public = " ".join(exposure_warnings(settings_for(tmp_path, host="0.0.0.0", public_reads=True)))
    assert "open to anyone on the network" in public


@pytest.mark.parametrize("token", ["", "short-token"])
def test_a_short_or_empty_token_is_refused(token: str) -> None:
    with pytest.raises(ValidationError, match="at least 16 characters"):
        Settings(token=token)


def test_acrov_serve_with_an_empty_token_says_so_in_one_line_and_exits_2(tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("acrov")
    run = subprocess.run([str(exe), "serve", "--port", "0", "--viser-port", "0", "--runs", str(tmp_path)],
                         env={**os.environ, "ACROV_TOKEN": ""}, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "ACROV_TOKEN" in lines[0] and "16" in lines[0], run.stderr


def test_on_a_network_bind_the_page_and_docs_need_the_token_and_the_console_url_sets_a_cookie(make_server) -> None:
    server = make_server(host="0.0.0.0")
    base = f"http://127.0.0.1:{server.port}"
    for path in ("/", "/docs", "/openapi.json", "/redoc"):
        refused = httpx.get(base + path)
        assert refused.status_code == 401 and refused.json()["code"] == "unauthorized", path
        assert httpx.get(base + path, headers=AUTH).status_code == 200, path
    page = httpx.get(f"{base}/?token={TOKEN}")
    assert page.status_code == 200 and "acrov_page_token" in page.headers["set-cookie"]
    assert "HttpOnly" in page.headers["set-cookie"] and "SameSite=Strict" in page.headers["set-cookie"]
    cookies = {"acrov_page_token": TOKEN}
    assert httpx.get(f"{base}/docs", cookies=cookies).status_code == 200
    assert httpx.get(f"{base}/?token=wrong-token-0123456789").status_code == 401
    # The cookie opens pages only: the API still needs the Authorization header.
    assert httpx.get(f"{base}/api/health", cookies=cookies).status_code == 401
    assert httpx.post(f"{base}/api/estop", cookies=cookies).status_code == 401


def test_public_reads_leave_the_page_and_docs_open_on_a_network_bind(make_server) -> None:
    server = make_server(host="0.0.0.0", public_reads=True)
    for path in ("/", "/docs", "/openapi.json"):
        assert httpx.get(f"http://127.0.0.1:{server.port}{path}").status_code == 200, path
