"""Fixtures of the browser tests: the real server (``acrov serve`` in a subprocess) and Debian's Chromium.

Chromium must be Debian's (``/usr/bin/chromium``): Playwright's own browser download fails
here, so ``playwright install`` is never called. Without it these tests are skipped, saying
how to enable them.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator
from urllib.parse import urlparse

import httpx
import pytest

CHROMIUM = Path(os.environ.get("ACROV_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "test-artifacts"
DOCS_IMG = REPO / "docs" / "img"
TOKEN = "browser-test-token-0123"
TIME_SCALE = 5.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class ServerProcess:
    """A running ``acrov serve``: its URLs, its token and its log."""

    proc: subprocess.Popen[str]
    port: int
    viser_port: int
    log_path: Path

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def console_url(self) -> str:
        return f"{self.url}/?token={TOKEN}"

    @property
    def scene_url(self) -> str:
        return f"http://127.0.0.1:{self.viser_port}"

    def api(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=10.0)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)


def start_server(tmp: Path, *extra_args: str) -> ServerProcess:
    """``acrov serve`` on free ports, scaled time, a known token; waits until the loop runs.

    ``extra_args`` go to ``acrov serve`` as they are (e.g. ``--host 0.0.0.0``: then reads need
    the token too); the tests always reach the server at 127.0.0.1.
    """
    port, viser_port = free_port(), free_port()
    log_path = tmp / "serve.log"
    env = {**os.environ, "ACROV_TOKEN": TOKEN, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "acrov_server.cli", "serve", "--port", str(port), "--viser-port", str(viser_port),
           "--time-scale", str(TIME_SCALE), "--runs", str(tmp / "runs"), *extra_args]
    log = log_path.open("w")
    proc = subprocess.Popen(cmd, cwd=tmp, env=env, stdout=log, stderr=subprocess.STDOUT, text=True)
    server = ServerProcess(proc, port, viser_port, log_path)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"acrov serve exited with {proc.returncode}:\n{server.log()}")
        try:
            if httpx.get(f"{server.url}/api/state", headers={"Authorization": f"Bearer {TOKEN}"},
                         timeout=1.0).status_code == 200:
                return server
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    server.stop()
    raise RuntimeError(f"acrov serve did not answer within 30 s:\n{server.log()}")


@pytest.fixture(scope="session")
def chromium_path() -> Path:
    if not CHROMIUM.exists():
        pytest.skip(f"Debian's Chromium is missing ({CHROMIUM}): install it with `sudo apt-get install chromium` "
                    "(or `make browser`) to run the browser tests")
    return CHROMIUM


@pytest.fixture(scope="session")
def browser(chromium_path: Path) -> Iterator[object]:
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed: `pip install -e '.[test]'` to run the browser tests")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(chromium_path), args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    """One server for every browser test (``fresh`` resets its vehicle): a start costs seconds."""
    s = start_server(tmp_path_factory.mktemp("acrov-serve"))
    yield s
    s.stop()


def make_ready(server: ServerProcess) -> None:
    """A fresh simulated vehicle: t = 0, manual, armed, default gains, no lease, the stick free to act."""
    with server.api() as api:
        # Take the lease from whoever holds it (a previous test's console), then drop it.
        lease = api.post("/api/lease", json={"client": "test-reset", "force": True}).json()["lease_id"]
        api.delete("/api/lease", headers={"X-Lease": lease}).raise_for_status()
        # A reset is refused while the e-stop is latched: re-arm first (or arm a disarmed vehicle).
        mode = api.get("/api/mode").json()
        if mode["active"] == "estop":
            api.put("/api/mode", json={"active": "manual"}).raise_for_status()
        elif not mode["armed"]:
            api.post("/api/arm").raise_for_status()
        api.post("/api/sim/reset", json={"default_gains": True}).raise_for_status()
        # An arm or a re-arm makes the stick pass through neutral before it acts: pass it now, so
        # that a test's first key press flies.
        assert api.post("/api/manual", json={}).json()["applied"] is True
        mode = api.get("/api/mode").json()
        assert mode["active"] == "manual" and mode["armed"] is True, mode


@pytest.fixture
def fresh(server: ServerProcess) -> ServerProcess:
    """The shared server with a fresh simulated vehicle (t = 0, manual, armed, default gains, no lease)."""
    make_ready(server)
    return server


class PageErrors(list):
    """Uncaught errors of the page: a test fails if any happened."""


@pytest.fixture
def page(browser: object, request: pytest.FixtureRequest) -> Iterator[object]:
    context = browser.new_context(viewport={"width": 1600, "height": 1000})  # type: ignore[attr-defined]
    external: list[str] = []

    def offline_only(route: object) -> None:  # the console must work offline: no CDN, no fonts
        url = route.request.url  # type: ignore[attr-defined]
        if urlparse(url).hostname in ("127.0.0.1", "localhost") or url.startswith("data:"):
            route.continue_()  # type: ignore[attr-defined]
        else:
            external.append(url)
            route.abort()  # type: ignore[attr-defined]

    context.route("**/*", offline_only)
    pg = context.new_page()
    errors = PageErrors()
    pg.on("pageerror", lambda exc: errors.append(str(exc)))
    pg.errors = errors  # type: ignore[attr-defined]
    yield pg
    ARTIFACTS.mkdir(exist_ok=True)
    if request.node.rep_call.failed if hasattr(request.node, "rep_call") else False:
        pg.screenshot(path=str(ARTIFACTS / f"failed-{request.node.name}.png"), full_page=True)
    context.close()
    assert not errors, f"uncaught errors in the console page: {errors}"
    assert not external, f"the console fetched from outside the server: {external}"


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


def updating_doc_images() -> bool:
    """``ACROV_UPDATE_DOC_IMAGES=1``: the tests refresh the README's pictures in docs/img/."""
    return os.environ.get("ACROV_UPDATE_DOC_IMAGES") == "1"


def screenshot(page: object, name: str, *, docs: bool = False, full_page: bool = False) -> Path:
    """Save a screenshot to test-artifacts/; with ACROV_UPDATE_DOC_IMAGES=1 also to docs/img/ for the README.

    Opt-in, so that a test run never leaves the committed README images modified.
    """
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path), full_page=full_page)  # type: ignore[attr-defined]
    if docs and updating_doc_images():
        DOCS_IMG.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, DOCS_IMG / f"{name}.png")
    return path
