"""The wheel runs outside the checkout (issue 34): built, installed in a fresh venv, served from another folder.

What is real and what is borrowed, so that the test proves "runs anywhere" within its time budget:

- The wheel and the sdist are built from this checkout with ``python -m build --no-isolation`` (offline:
  the build backend is this environment's setuptools) and checked with ``twine check``. They are cached
  in ``.pytest_cache/acrov-dist/KEY/``, KEY a hash of pyproject.toml, the README and every file of the
  three packages: any change of the source builds them again.
- The venv is new for each session, in a temporary folder, made with ``venv --without-pip``; the wheel
  is installed into it by pip (``--no-deps --no-index``: the package and its console script ``acrov``
  come from the wheel alone). Its third-party dependencies are this environment's site-packages,
  appended to ``sys.path`` by a ``.pth`` path line: such a line adds the folder only (its own ``.pth``
  files, among them the editable install's finder of the checkout, are not run), so no module of the
  checkout can be imported. A test checks exactly that, and that every requirement the wheel declares
  is installed. Downloading the dependencies from the package index instead costs minutes.
- numba is hidden from the venv (it is the extra ``acrov[compiled]``): the base install must work
  without it.
- Every command runs with its working directory in another temporary folder, without PYTHONPATH or
  ACROV_* variables, and with HOME there too.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import sysconfig
import threading
import time
from pathlib import Path
from typing import Iterator

import httpx
import pytest

from acrov_client import AcrovClient

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("acrov_core", "acrov_server", "acrov_client")
TOKEN = "install-test-token-0123456789"


def _source_key() -> str:
    digest = hashlib.sha256()
    files = [ROOT / "pyproject.toml", ROOT / "README.md"]
    for package in PACKAGES:
        files += sorted(p for p in (ROOT / package).rglob("*")
                        if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc")
    for f in files:
        digest.update(str(f.relative_to(ROOT)).encode() + b"\0" + f.read_bytes() + b"\0")
    return digest.hexdigest()[:20]


@pytest.fixture(scope="module")
def dist() -> Path:
    """The folder of the wheel and the sdist of this source (built once per source hash)."""
    if shutil.which("git") is None:  # pragma: no cover
        pytest.skip("no git")
    pytest.importorskip("build")
    cache = ROOT / ".pytest_cache" / "acrov-dist" / _source_key()
    if not list(cache.glob("*.whl")) or not (cache / "twine-ok").exists():
        shutil.rmtree(cache, ignore_errors=True)
        staging = cache.with_name(cache.name + ".tmp")
        shutil.rmtree(staging, ignore_errors=True)
        build = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(staging), str(ROOT)],
                               capture_output=True, text=True, timeout=300)
        assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
        found = sorted(staging.iterdir())
        assert sorted(p.suffix for p in found) == [".gz", ".whl"], found
        check = subprocess.run([sys.executable, "-m", "twine", "check", "--strict", *map(str, found)],
                               capture_output=True, text=True, timeout=120)
        assert check.returncode == 0, check.stdout + check.stderr
        (staging / "twine-ok").write_text(check.stdout)
        staging.rename(cache)
    return cache


def test_the_wheel_carries_the_console_and_the_data(dist: Path) -> None:
    import tarfile
    import zipfile

    wheel = next(dist.glob("*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"acrov_server/frontend/index.html", "acrov_server/frontend/js/main.js",
            "acrov_core/data/scenarios/nominal.toml", "acrov_core/data/scenarios/plants/pool.toml",
            "acrov_core/data/campaigns/thesis-uncertainty.toml", "acrov_core/py.typed"} <= names
    shipped = {f"acrov_core/data/scenarios/{p.name}" for p in (ROOT / "acrov_core/data/scenarios").glob("*.toml")}
    assert shipped <= names
    assert not any(n.startswith(("tests/", "benchmarks/")) for n in names)
    sdist = next(dist.glob("*.tar.gz"))
    with tarfile.open(sdist) as tar:
        members = {m.name.split("/", 1)[1] for m in tar.getmembers() if "/" in m.name}
    assert {"pyproject.toml", "README.md", "acrov_server/frontend/index.html",
            "acrov_core/data/scenarios/nominal.toml"} <= members


@pytest.fixture(scope="module")
def venv(dist: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with the wheel installed (its dependencies borrowed, numba hidden: see the module's doc)."""
    root = tmp_path_factory.mktemp("venv")
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(root)], check=True, timeout=120)
    paths = sysconfig.get_paths()
    site = Path(subprocess.run([str(root / "bin" / "python"), "-c", "import sysconfig; "
                                "print(sysconfig.get_paths()['purelib'])"], capture_output=True, text=True,
                               check=True).stdout.strip())
    wheel = next(dist.glob("*.whl"))
    # Installed before the dependencies are borrowed, and without PYTHONPATH: pip must not take the checkout's
    # editable install (or its acrov.egg-info) for this one.
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(root / "bin" / "python"), "install",
                              "--no-deps", "--no-index", "--quiet", str(wheel)], capture_output=True, text=True,
                             timeout=300, env=_env(root), cwd=root)
    assert install.returncode == 0, install.stdout + install.stderr
    assert (root / "bin" / "acrov").exists() and (site / "acrov_server" / "frontend" / "index.html").exists()
    borrowed = list(dict.fromkeys([paths["purelib"], paths["platlib"]]))
    (site / "_acrov_test_dependencies.pth").write_text(
        "\n".join(borrowed) + "\nimport sys; sys.modules['numba'] = None  # acrov[compiled] is not installed\n")
    return root


@pytest.fixture
def elsewhere(tmp_path: Path) -> Path:
    """A working folder that is not the checkout."""
    where = tmp_path / "elsewhere"
    where.mkdir()
    return where


def _env(home: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH" and not k.startswith("ACROV_")}
    env["HOME"] = str(home)
    env.pop("XDG_DATA_HOME", None)
    env.pop("XDG_CONFIG_HOME", None)
    return env


def _acrov(venv: Path, cwd: Path, *args: str, timeout: float = 180) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(venv / "bin" / "acrov"), *args], cwd=cwd, env=_env(cwd), capture_output=True,
                          text=True, timeout=timeout)


def test_the_venv_sees_no_checkout(venv: Path, elsewhere: Path) -> None:
    probe = ("import json, sys, importlib.metadata as m, acrov_core, acrov_server, acrov_client\n"
             "from acrov_server.settings import FRONTEND_DIR\n"
             "from acrov_core.experiments.data_folders import SHIPPED_SCENARIOS\n"
             "reqs = [r.split(';')[0] for r in m.requires('acrov') if 'extra ==' not in r]\n"
             "names = [__import__('re').split('[<>=!\\[ ]', r, maxsplit=1)[0] for r in reqs]\n"
             "found = {n: m.version(n) for n in names}  # PackageNotFoundError if one is not installed\n"
             "print(json.dumps({'files': [acrov_core.__file__, acrov_server.__file__, acrov_client.__file__, "
             "str(FRONTEND_DIR), str(SHIPPED_SCENARIOS)], 'path': sys.path, 'requires': found, "
             "'version': m.version('acrov')}))\n")
    out = subprocess.run([str(venv / "bin" / "python"), "-c", probe], cwd=elsewhere, env=_env(elsewhere),
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout)
    for f in seen["files"]:
        assert Path(f).is_relative_to(venv), f
        assert not Path(f).is_relative_to(ROOT), f
    assert not any(Path(p).resolve() == ROOT for p in seen["path"] if p)
    assert "numba" not in seen["requires"] and "platformdirs" in seen["requires"]
    version = _acrov(venv, elsewhere, "--version")
    assert version.stdout.strip() == f"acrov {seen['version']}", version


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Lines:
    """A process's stdout, read by a thread (so that waiting for a line has a deadline)."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        self._proc = proc
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self._proc.stdout is not None
        for line in self._proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, needle: str, timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in self.lines:
                if needle in line:
                    return line
            if self._proc.poll() is not None:
                break
            time.sleep(0.1)
        raise AssertionError(f"no {needle!r} in the output: " + "\n".join(self.lines[-40:]))


@pytest.fixture
def served(venv: Path, elsewhere: Path, tmp_path: Path) -> Iterator[tuple[str, Path, _Lines]]:
    """``acrov serve --data-dir DATA --config FILE`` of the venv, from another folder."""
    data = tmp_path / "data"
    config = tmp_path / "acrov.toml"
    port = _free_port()
    config.write_text(f'port = {port}\nviser_port = 0\ntime_scale = 40.0\ntoken = "{TOKEN}"\nscenario = "nominal"\n')
    proc = subprocess.Popen([str(venv / "bin" / "acrov"), "serve", "--data-dir", str(data), "--config", str(config)],
                            cwd=elsewhere, env=_env(elsewhere), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    lines = _Lines(proc)
    try:
        lines.wait_for("console:", 120)
        yield f"http://127.0.0.1:{port}", data, lines
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:  # pragma: no cover
            proc.kill()
            proc.wait()


_IMPORT = re.compile(r"""(?:import|from)\s*(?:[\w*{}\s,]*\sfrom\s*)?["'](\.{1,2}/[^"']+)["']""")
_SRC = re.compile(r"""(?:src|href)=["']([^"'#?]+\.(?:js|css))["']""")


def _page_assets(http: httpx.Client) -> list[str]:
    """The console page's scripts and styles, and every module they import (relative imports), all fetched."""
    page = http.get("/")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"], page.text[:200]
    todo = ["/" + s.lstrip("./") for s in _SRC.findall(page.text)]
    assert any(s.endswith(".js") for s in todo), page.text[:500]
    seen: list[str] = []
    while todo:
        url = todo.pop()
        if url in seen:
            continue
        seen.append(url)
        response = http.get(url)
        assert response.status_code == 200, (url, response.status_code)
        if url.endswith(".js"):
            base = url.rsplit("/", 1)[0]
            for rel in _IMPORT.findall(response.text):
                todo.append(str(Path(base, rel)).replace("\\", "/") if not rel.startswith("../") else
                            str(Path(base).parent / rel[3:]))
    return seen


def test_serve_from_anywhere_console_health_flight_and_recording(served: tuple[str, Path, _Lines]) -> None:
    base, data, lines = served
    assert lines.wait_for("data folder:", 5).endswith(str(data))
    with httpx.Client(base_url=base, timeout=20) as http:
        assets = _page_assets(http)
        assert sum(a.endswith(".js") for a in assets) >= 10, assets  # main.js and the modules it imports
        assert any(a.endswith(".css") for a in assets)
        health = http.get("/api/health")
        assert health.status_code == 200, health.text
        assert health.json()
    with AcrovClient(base, token=TOKEN, timeout_s=60) as client:  # a loaded machine: metrics in a worker
        reset = client.reset_sim(seed=1, controller="pid", default_gains=True, trajectory_id="scenario")
        assert reset.run_id is not None  # a reset starts a new recording
        for frame in client.telemetry(rate=10, timeout_s=60):
            assert frame["mode"]["active"] == "trajectory"
            if frame["t"] >= 20.0:
                break
        detail = client.run(reset.run_id, until_s=20.0)
    assert detail.metrics is not None, detail.metrics_error
    csv_path = data / "recordings" / reset.run_id / "telemetry.csv"
    deadline = time.monotonic() + 30
    rows = 0
    while time.monotonic() < deadline:  # flushed every second (wall clock)
        rows = max(0, len(csv_path.read_text().splitlines()) - 1) if csv_path.exists() else 0
        if rows >= 150:
            break
        time.sleep(0.2)
    assert rows >= 150, rows  # 20 s of vehicle time at 10 Hz, less what is not flushed yet
    assert (data / "recordings" / reset.run_id / "meta.json").exists()


def test_run_compare_emulate_and_config_from_anywhere(venv: Path, elsewhere: Path, tmp_path: Path) -> None:
    run = _acrov(venv, elsewhere, "run", "nominal", "--json", "--duration", "15", "--out", str(tmp_path / "out"))
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert (result["scenario"], result["controller"], result["duration_s"]) == ("nominal", "pid", 15.0)
    assert set(result["depth"]) >= {"settling_time_s", "ss_max_error_m", "ss_rmse_m"}
    compare = _acrov(venv, elsewhere, "compare", "--scenarios", "nominal", "--controllers", "pid", "--json",
                     "--no-progress", "--workers", "1", "--out", str(tmp_path / "cmp"))
    assert compare.returncode == 0, compare.stderr
    assert [r["controller"] for r in json.loads(compare.stdout)] == ["pid"]
    listed = _acrov(venv, elsewhere, "scenarios")
    assert listed.returncode == 0 and "pool-impacts" in listed.stdout and "roll-disk-1" in listed.stdout
    config = tmp_path / "acrov.toml"
    made = _acrov(venv, elsewhere, "config", "example", str(config))
    assert made.returncode == 0, made.stderr
    config.write_text(config.read_text() + "\nport = 8123\n")
    shown = _acrov(venv, elsewhere, "config", "show", "--config", str(config), "--json")
    assert shown.returncode == 0, shown.stderr
    effective = json.loads(shown.stdout)
    assert effective["port"] == {"value": 8123, "source": f"file {config}"}
    assert effective["frontend_dir"]["value"].startswith(str(venv))
    emulator = subprocess.Popen([str(venv / "bin" / "acrov"), "emulate", "--no-status"], cwd=elsewhere,
                                env=_env(elsewhere), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = _Lines(emulator).wait_for("serve it:", 60)
        assert "acrov serve --backend hardware --serial /dev/" in line
    finally:
        emulator.terminate()
        emulator.wait(timeout=30)
