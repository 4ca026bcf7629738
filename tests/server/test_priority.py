"""``acrov serve``'s scheduling: the loop real-time, every other server thread above other processes, the
Foxglove SDK's own threads and the offload workers not (docs/server.md, "The other doors", finding 4).

A real ``acrov serve`` process, its threads read from /proc (Linux). Raising priorities needs
CAP_SYS_NICE: without it the server says so (``loop_priority`` null) and the test is skipped.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from acrov_server.priority import SERVER_NICE
from acrov_server.jobs.offload import WORKER_NICE

TOKEN = "priority-test-token-0123456789"

pytestmark = pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads threads from /proc (Linux)")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stat(path: Path) -> list[str]:
    """The fields of a /proc stat file after ``comm`` (field 3 first): comm may hold spaces."""
    text = path.read_text()
    return text[text.rindex(")") + 2:].split()


def _nice(path: Path) -> int:
    return int(_stat(path)[16])  # field 19


def _nice_of(pid: int) -> int | None:
    try:
        return _nice(Path(f"/proc/{pid}/stat"))
    except (OSError, ValueError, IndexError):
        return None  # gone meanwhile


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(_stat(stat)[1]) == pid:  # field 4: the parent
                out.append(int(stat.parent.name))
        except (OSError, ValueError, IndexError):
            continue
    return out


def _descendants(pid: int) -> list[int]:
    found, todo = [], [pid]
    while todo:
        kids = _children(todo.pop())
        found += kids
        todo += kids
    return found


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp("priority")
    port = _free_port()
    exe = Path(sys.executable).with_name("acrov")
    proc = subprocess.Popen([str(exe), "serve", "--port", str(port), "--viser-port", str(_free_port()),
                             "--foxglove-port", "0", "--runs", str(tmp / "runs")],
                            env={**os.environ, "ACROV_TOKEN": TOKEN},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60  # a guard against a server that never starts
        health = None
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                r = httpx.get(f"{url}/api/health", headers={"Authorization": f"Bearer {TOKEN}"}, timeout=2.0)
                if r.status_code == 200 and r.json()["steps"] > 0:
                    health = r.json()
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        assert health is not None, "acrov serve did not start"
        # The offload workers start in the background at start-up (a fork server, then its workers): wait
        # until a process below the server's niceness is there (or the guard's deadline).
        while time.monotonic() < deadline and all(_nice_of(p) == SERVER_NICE for p in _descendants(proc.pid)):
            time.sleep(0.2)
        yield proc.pid, health
    finally:
        proc.terminate()
        proc.wait(timeout=15)


def test_the_loop_is_real_time_and_the_server_threads_run_at_the_server_niceness(served) -> None:
    pid, health = served
    if health["loop_priority"] is None:
        pytest.skip("no CAP_SYS_NICE here: the server runs at the default priority")
    assert health["loop_priority"].startswith("SCHED_RR")
    assert _nice(Path(f"/proc/{pid}/task/{pid}/stat")) == SERVER_NICE  # the web's thread, which starts the others
    nices = [_nice(t / "stat") for t in Path(f"/proc/{pid}/task").iterdir()]
    # Threads that numpy's BLAS starts at import, before the server raises it, keep 0; they never take
    # the interpreter lock. Every thread the server starts inherits SERVER_NICE.
    assert nices.count(SERVER_NICE) >= 4, nices


def test_the_offload_workers_run_below_everything(served) -> None:
    pid, health = served
    if health["loop_priority"] is None:
        pytest.skip("no CAP_SYS_NICE here: the server runs at the default priority")
    workers = _descendants(pid)
    assert workers
    # The fork server (a child at the server's niceness) and its workers, set absolutely to WORKER_NICE.
    nices = {_nice_of(w) for w in workers} - {None}
    assert WORKER_NICE in nices and 0 not in nices, nices


def test_the_foxglove_sdk_threads_run_at_the_default_priority(served) -> None:
    # They never take the interpreter lock; raised, a client flood on them took the CPU from the threads
    # that hold it (the loop's periods up to 123 ms late under python -m benchmarks.hostile_load --doors all).
    pid, health = served
    if health["loop_priority"] is None:
        pytest.skip("no CAP_SYS_NICE here: the server runs at the default priority")
    tasks = [t for t in Path(f"/proc/{pid}/task").iterdir() if (t / "comm").read_text().startswith("tokio")]
    assert tasks  # the SDK's runtime is there (its threads are named by tokio)
    assert {_nice(t / "stat") for t in tasks} == {0}
