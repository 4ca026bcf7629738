"""``acrov doctor`` (issue 34): it fails on a read-only data folder and a busy port, and names the fix."""

from __future__ import annotations

from collections.abc import Iterator

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from acrov_server.cli import main
from acrov_server.doctor import check_clock, check_data_dir, check_port, check_serial, check_url

ROOT = Path(__file__).resolve().parents[2]


def _can_bind_mount_read_only(folder: Path) -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", f"mount --bind {folder} {folder} && "
                            f"mount -o remount,bind,ro {folder} {folder} && ! touch {folder}/x"],
                           capture_output=True, timeout=30)
    return probe.returncode == 0


@pytest.fixture
def busy_port() -> Iterator[tuple[socket.socket, int]]:
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen()
    yield sock, sock.getsockname()[1]
    sock.close()


def test_doctor_fails_on_a_read_only_data_folder_and_a_busy_port(tmp_path: Path, busy_port) -> None:
    data = tmp_path / "data"
    data.mkdir()
    _, port = busy_port
    doctor = [sys.executable, "-m", "acrov_server.cli", "doctor", "--data-dir", str(data), "--port", str(port),
              "--viser-port", "0"]
    env = {**{k: v for k, v in os.environ.items() if not k.startswith("ACROV_")}, "PYTHONPATH": str(ROOT)}
    if os.geteuid() != 0:
        data.chmod(0o555)
        command = doctor
    elif _can_bind_mount_read_only(data):  # root writes through permission bits: a read-only mount it is
        inner = " ".join(f"'{a}'" for a in doctor)
        command = ["unshare", "-rm", "sh", "-c",
                   f"mount --bind {data} {data} && mount -o remount,bind,ro {data} {data} && exec {inner}"]
    else:  # pragma: no cover
        pytest.skip("root without a way to make a read-only folder")
    out = subprocess.run(command, capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    assert out.returncode == 1, out.stdout + out.stderr
    lines = out.stdout.splitlines()
    failed = [i for i, line in enumerate(lines) if line.startswith("FAIL")]
    assert [lines[i].split(":")[0] for i in failed] == ["FAIL data folder writable", f"FAIL HTTP port {port} free"]
    for i in failed:
        assert lines[i + 1].lstrip().startswith("fix: ")
    assert "--data-dir DIR, ACROV_DATA_DIR or data_dir" in lines[failed[0] + 1]
    assert f"choose another port: --port N" in lines[failed[1] + 1]
    assert "ok   clock" in out.stdout and "ok   numba cache" in out.stdout
    data.chmod(0o755)


def test_doctor_passes_on_a_good_install(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    for key in list(os.environ):
        if key.startswith("ACROV_"):
            monkeypatch.delenv(key)
    code = main(["doctor", "--data-dir", str(tmp_path / "data"), "--port", "0", "--viser-port", "0",
                 "--disk-warn-free-mb", "1"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "FAIL" not in out and out.strip().splitlines()[-1].endswith("checks pass")


def test_each_check_names_its_fix(tmp_path: Path, busy_port) -> None:
    full = check_data_dir(tmp_path, min_free_bytes=1 << 62)
    assert [c.ok for c in full] == [True, False] and "retention_days" in full[1].fix
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("")
    assert not check_data_dir(not_a_folder / "data", min_free_bytes=0)[0].ok
    _, port = busy_port
    assert not check_port("127.0.0.1", port, what="HTTP", flag="--port").ok
    assert check_port("127.0.0.1", 0, what="HTTP", flag="--port").ok
    missing = check_serial(str(tmp_path / "ttyUSB9"))
    assert not missing.ok and "/dev/serial/by-id/" in missing.fix
    closed = check_url(f"http://127.0.0.1:{_closed_port()}/stream", what="camera", timeout_s=2)
    assert not closed.ok and "camera" in closed.fix
    assert check_url(f"http://127.0.0.1:{port}/stream", what="camera").ok  # something listens: reachable
    assert check_url(f"tcp:127.0.0.1:{port}", what="MAVLink").ok
    early = check_clock(now=lambda: 1_000_000_000.0)  # 2001
    assert not early.ok and "timedatectl" in early.fix


def test_serial_permissions_name_the_group(tmp_path: Path) -> None:
    if os.geteuid() == 0:
        pytest.skip("root may open any device")
    device = tmp_path / "ttyUSB0"
    device.write_text("")
    device.chmod(0o600)
    os.chown(device, -1, os.getgid())
    device.chmod(0o000)
    result = check_serial(str(device))
    assert not result.ok and "usermod -aG" in result.fix


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
