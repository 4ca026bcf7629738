"""Fixtures of the browser tests: the real server (``acrov serve`` in a subprocess) and Debian's Chromium.

Chromium must be Debian's (``/usr/bin/chromium``): Playwright's own browser download fails
here, so ``playwright install`` is never called. Without it these tests are skipped, saying
how to enable them.
"""

from __future__ import annotations

import os
import re
import io
import shutil
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generator, Iterator
from urllib.parse import urlparse

import httpx
import pytest

if TYPE_CHECKING:  # only for annotations: matplotlib is imported where a frame is drawn
    from matplotlib.patches import Rectangle
    from pluggy import Result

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

    def kill(self) -> None:
        """SIGKILL: a crash (its worker processes exit by themselves once it is gone)."""
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=5)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)


def start_server(tmp: Path, *extra_args: str, port: int | None = None, viser_port: int | None = None,
                 startup_s: float = 90.0) -> ServerProcess:
    """``acrov serve`` on free ports (or the given ones: a restart), scaled time, a known token; waits until the loop runs.

    ``extra_args`` go to ``acrov serve`` as they are (e.g. ``--host 0.0.0.0``: then reads need
    the token too); the tests always reach the server at 127.0.0.1.
    """
    port, viser_port = port or free_port(), viser_port or free_port()
    log_path = tmp / "serve.log"
    env = {**os.environ, "ACROV_TOKEN": TOKEN, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "acrov_server.cli", "serve", "--port", str(port), "--viser-port", str(viser_port),
           "--time-scale", str(TIME_SCALE), "--runs", str(tmp / "runs"), *extra_args]
    log = log_path.open("a")
    proc = subprocess.Popen(cmd, cwd=tmp, env=env, stdout=log, stderr=subprocess.STDOUT, text=True)
    server = ServerProcess(proc, port, viser_port, log_path)
    deadline = time.monotonic() + startup_s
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
    raise RuntimeError(f"acrov serve did not answer within {startup_s:g} s:\n{server.log()}")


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


def camera_frames(count: int = 6) -> list[bytes]:
    """A few JPEG frames of a made-up underwater view (a dam wall drifting by), drawn with matplotlib."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    frames = []
    for k in range(count):
        fig = Figure(figsize=(6.4, 3.6), dpi=50)
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0, 0, 1, 1))
        ax.set_axis_off()
        ax.set_xlim(0, 16)
        ax.set_ylim(0, 9)
        ax.imshow([[0.0], [1.0]], extent=(0, 16, 0, 9), cmap="ocean", vmin=-0.4, vmax=1.6, aspect="auto")
        for row in range(4):  # the wall's blocks, drifting left a little each frame
            for col in range(-1, 6):
                x = col * 3.2 + (row % 2) * 1.6 - k * 0.25
                ax.add_patch(_block(x, 0.4 + row * 1.3))
        ax.text(15.6, 0.3, f"CAM test frame {k}", ha="right", color="white", fontsize=9)
        buf = io.BytesIO()
        fig.savefig(buf, format="jpeg")
        frames.append(buf.getvalue())
    return frames


def _block(x: float, y: float) -> Rectangle:
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), 3.0, 1.1, facecolor="#4f6f6a", edgecolor="#1d2f2c", linewidth=2, alpha=0.85)


@dataclass
class MjpegCamera:
    """An MJPEG stream on loop-back (multipart/x-mixed-replace, a few JPEG frames in a loop, 5 a second)."""

    httpd: ThreadingHTTPServer
    thread: threading.Thread
    frames: list[bytes]
    stop: threading.Event = field(default_factory=threading.Event)
    served: int = 0  # frames sent, over all clients

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/stream.mjpg"

    def close(self) -> None:
        self.stop.set()
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=5)
        assert not self.thread.is_alive()


def start_camera() -> MjpegCamera:
    frames = camera_frames()
    camera: MjpegCamera  # bound below, before the server answers; the handler reads it

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args: object) -> None:  # quiet
            pass

        def do_GET(self) -> None:
            if self.path != "/stream.mjpg":
                self.send_error(404)
                return
            self.send_response(200)
            self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=acrovframe")
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            k = 0
            try:
                while not camera.stop.is_set():
                    jpeg = frames[k % len(frames)]
                    self.wfile.write(b"--acrovframe\r\nContent-Type: image/jpeg\r\n"
                                     + f"Content-Length: {len(jpeg)}\r\n\r\n".encode() + jpeg + b"\r\n")
                    self.wfile.flush()
                    camera.served += 1
                    k += 1
                    camera.stop.wait(0.2)
            except (BrokenPipeError, ConnectionResetError):
                pass  # the page went away

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    httpd.daemon_threads = True
    thread = threading.Thread(target=httpd.serve_forever, name="mjpeg-camera", daemon=True)
    camera = MjpegCamera(httpd, thread, frames)
    thread.start()
    return camera


@pytest.fixture(scope="session")
def camera() -> Iterator[MjpegCamera]:
    """The shared server's camera: an MJPEG stream a test fixture makes on loop-back."""
    cam = start_camera()
    yield cam
    cam.close()


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory, camera: MjpegCamera) -> Iterator[ServerProcess]:
    """One server for every browser test (``fresh`` resets its vehicle): a start costs seconds.

    Its camera is the ``camera`` fixture's MJPEG stream (shown under the console's HUD).
    """
    s = start_server(tmp_path_factory.mktemp("acrov-serve"), "--camera-url", camera.url)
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
        api.post("/api/sim/reset", json={"default_gains": True}).raise_for_status()
        # After the reset: a fresh vehicle passes the pre-dive checks a test's faults may have failed.
        if not api.get("/api/mode").json()["armed"]:
            api.post("/api/arm").raise_for_status()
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


class PageErrors(list[str]):
    """Uncaught errors of the page: a test fails if any happened."""


@pytest.fixture(scope="session")
def openapi(server: ServerProcess) -> dict[str, Any]:
    with server.api() as api:
        return api.get("/openapi.json").json()


def _resolve(schema: dict[str, Any], spec: dict[str, Any]) -> list[dict[str, Any]]:
    """The alternatives a schema stands for ($ref followed, anyOf/oneOf/allOf flattened)."""
    if "$ref" in schema:
        return _resolve(spec["components"]["schemas"][schema["$ref"].split("/")[-1]], spec)
    for key in ("anyOf", "oneOf"):
        if key in schema:
            return [alt for sub in schema[key] for alt in _resolve(sub, spec)]
    if "allOf" in schema:
        merged: dict[str, Any] = {"properties": {}}
        for sub in schema["allOf"]:
            for alt in _resolve(sub, spec):
                merged["properties"].update(alt.get("properties", {}))
        return [merged]
    return [schema]


def _child(schema: dict[str, Any], key: str, spec: dict[str, Any]) -> list[dict[str, Any]]:
    """The schemas of ``key`` ("[]": an item) below ``schema``: empty when no alternative has it."""
    out: list[dict[str, Any]] = []
    for alt in _resolve(schema, spec):
        if key == "[]":
            if "items" in alt:
                out.append(alt["items"] if isinstance(alt["items"], dict) else {})
            out.extend(alt.get("prefixItems", []))
        elif key in alt.get("properties", {}):
            out.append(alt["properties"][key])
        elif isinstance(alt.get("additionalProperties"), dict):
            out.append(alt["additionalProperties"])
        elif alt.get("additionalProperties") is True or (alt.get("type") == "object" and "properties" not in alt):
            out.append({})  # a free-form mapping (gains, a JSON Schema): any key
        elif not alt:
            out.append({})  # any value
    return out


def _response_schema(where: str, spec: dict[str, Any]) -> dict[str, Any] | None:
    """The documented schema of what the console records as ``where`` ("GET /api/x", "error POST /api/y", "ws ...")."""
    if where.startswith("ws "):
        frame = spec["components"]["schemas"]["TelemetryFrame"]
        return {"properties": {**frame["properties"], "dropped": {"type": "integer"}}}
    if where.startswith("error "):
        return {"$ref": "#/components/schemas/ErrorOut"}
    method, path = where.split(" ", 1)
    for template, ops in spec["paths"].items():
        pattern = "".join("[^/]+" if part.startswith("{") else re.escape(part)
                          for part in re.split(r"(\{[^/]+\})", template))
        if re.fullmatch(pattern, path) and method.lower() in ops:
            responses = ops[method.lower()]["responses"]
            ok = next((r for code, r in responses.items() if code.startswith("2")), None)
            return None if ok is None else ok["content"]["application/json"]["schema"]
    return None


def contract_violations(reads: list[str], spec: dict[str, Any]) -> list[str]:
    """Every recorded read ("<where>: a.b[].c") that the OpenAPI document does not have."""
    bad = []
    for read in reads:
        where, path = read.split(": ", 1)
        schema = _response_schema(where, spec)
        if schema is None:
            bad.append(f"{read} (no documented answer for {where})")
            continue
        nodes = [schema]
        for key in re.findall(r"\[\]|[^.\[\]]+", path):
            nodes = [c for n in nodes for c in _child(n, key, spec)]
            if not nodes:
                bad.append(read)
                break
    return bad


#: Installed before the console's scripts: it then records every field it reads of the server's answers.
RECORD_READS = "window.__acrovReads = new Set();"


@pytest.fixture
def page(browser: object, request: pytest.FixtureRequest, openapi: dict[str, Any]) -> Iterator[object]:
    """A console page (1600x1000) whose reads of the server's answers are checked against /openapi.json."""
    context = browser.new_context(viewport={"width": 1600, "height": 1000})  # type: ignore[attr-defined]
    context.add_init_script(RECORD_READS)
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
    pg.errors = errors
    yield pg
    ARTIFACTS.mkdir(exist_ok=True)
    if request.node.rep_call.failed if hasattr(request.node, "rep_call") else False:
        pg.screenshot(path=str(ARTIFACTS / f"failed-{request.node.name}.png"), full_page=True)
    reads = [] if pg.is_closed() else pg.evaluate("() => [...(window.__acrovReads ?? [])]")
    context.close()
    violations = contract_violations(reads, openapi)
    assert not violations, f"the console read fields the API does not document: {violations}"
    assert not errors, f"uncaught errors in the console page: {errors}"
    assert not external, f"the console fetched from outside the server: {external}"


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Generator[None, Result[pytest.TestReport], None]:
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
