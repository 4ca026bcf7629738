"""``acrov doctor``: what a field install gets wrong, each with how to fix it.

The checks read the same settings as ``acrov serve`` (flags, ``ACROV_*``, ``--config``): the data
folder is writable and has room, the HTTP, 3D-scene and Foxglove ports are free, the serial device
exists and this user may open it (the ``dialout`` group), the camera and the listening MAVLink
endpoints are reachable, numba's cache folder is writable, and the clock is sane (not before this
release, synchronised where ``timedatectl`` can tell). Exit 0 only when every check passes.
"""

from __future__ import annotations

import argparse
import errno
import grp
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable
from urllib.parse import urlsplit

from acrov_server.settings import Settings

__all__ = ["Check", "run_checks", "add_subparsers", "check_data_dir", "check_port", "check_serial",
           "check_url", "check_numba_cache", "check_clock"]

#: A clock before this is wrong (this release was made after it) [Unix s]: 2026-01-01T00:00:00Z.
EARLIEST_SANE_CLOCK = 1767225600.0


@dataclass(frozen=True, slots=True)
class Check:
    """One check: its name, whether it passed, what was found, and the fix when it failed."""

    name: str
    ok: bool
    detail: str
    fix: str = ""


def check_data_dir(path: Path, *, min_free_bytes: int) -> list[Check]:
    """The data folder can be created and written, and has at least ``min_free_bytes`` free."""
    out = []
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".acrov-doctor-"):
            pass
    except OSError as exc:
        owner = _owner(path)
        out.append(Check("data folder writable", False, f"{path}: {exc.strerror or exc}",
                         f"give this user write access (sudo chown -R {_user()} {path}{owner}) or choose another "
                         "folder: --data-dir DIR, ACROV_DATA_DIR or data_dir in the configuration file"))
        return out
    out.append(Check("data folder writable", True, str(path)))
    free = shutil.disk_usage(path).free
    out.append(Check("data folder free space", free >= min_free_bytes,
                     f"{free / 1e9:.2f} GB free on {path}'s disk (the disk_low alert is raised below "
                     f"{min_free_bytes / 1e6:.0f} MB)",
                     "" if free >= min_free_bytes else "delete old recordings (or set retention_days / retention_gb)"
                     " or move the data folder to a bigger disk (--data-dir)"))
    return out


def _user() -> str:
    import getpass

    try:
        return getpass.getuser()
    except (KeyError, OSError):  # pragma: no cover - no name for this uid
        return str(os.getuid())


def _owner(path: Path) -> str:
    probe = path
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    try:
        import pwd

        return f"; it belongs to {pwd.getpwuid(probe.stat().st_uid).pw_name}"
    except (KeyError, OSError):
        return ""


def check_port(host: str, port: int, *, what: str, flag: str) -> Check:
    """Nothing listens on ``host:port`` yet (a bind succeeds); port 0 always passes."""
    name = f"{what} port {port} free"
    if port == 0:
        return Check(name, True, "0: any free port")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn binds: TIME_WAIT is no conflict
        try:
            sock.bind((host, port))
        except OSError as exc:
            busy = exc.errno == errno.EADDRINUSE
            return Check(name, False, f"{host}:{port}: {exc.strerror}",
                         f"stop what listens there (ss -ltnp 'sport = :{port}' shows it, e.g. another acrov serve)"
                         f" or choose another port: {flag} N" if busy else
                         f"{host} is not an address of this machine, or binding needs privileges: choose another "
                         f"--host or a port above 1023 ({flag} N)")
    return Check(name, True, f"{host}:{port}")


def check_serial(device: str) -> Check:
    """The serial device exists and this user may read and write it."""
    path = Path(device)
    if not path.exists():
        return Check("serial device", False, f"{device} does not exist",
                     "plug the sensor board's USB serial adapter in and find its name (ls /dev/ttyUSB* /dev/ttyACM* "
                     "/dev/serial/by-id/), then --serial DEV")
    if os.access(path, os.R_OK | os.W_OK):
        return Check("serial device", True, f"{device} readable and writable")
    try:
        group = grp.getgrgid(path.stat().st_gid).gr_name
    except (KeyError, OSError):
        group = "dialout"
    return Check("serial device", False, f"{device}: permission denied (group {group})",
                 f"add this user to the {group} group: sudo usermod -aG {group} {_user()}, then log out and in (the "
                 "service: SupplementaryGroups=" + group + " in its unit)")


def check_url(url: str, *, what: str, timeout_s: float = 2.0) -> Check:
    """A TCP connection to the URL's host and port opens within ``timeout_s`` (UDP: the address resolves)."""
    target = url if "://" in url else "tcp://" + url.split(":", 1)[-1]  # MAVLink's tcp:HOST:PORT
    parts = urlsplit(target)
    host, port = parts.hostname, parts.port or (443 if parts.scheme == "https" else 80)
    if not host:
        return Check(f"{what} reachable", False, f"{url}: no host", f"give {what} as scheme://HOST:PORT")
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        return Check(f"{what} reachable", False, f"{url}: {exc.strerror or exc}",
                     f"check that {what} is powered and on the network (ping {host}), and that the URL's host and "
                     f"port are right")
    return Check(f"{what} reachable", True, url)


def check_udp_target(url: str, *, what: str) -> Check:
    """A UDP peer cannot be probed without its answer: its address must at least resolve."""
    rest = url.split(":", 1)[1] if ":" in url else url
    rest = rest.split("//", 1)[-1]
    host = rest.rsplit(":", 1)[0]
    try:
        socket.getaddrinfo(host, None)
    except OSError as exc:
        return Check(f"{what} address", False, f"{url}: {exc}", f"correct the host of {url}")
    return Check(f"{what} address", True, f"{url} (UDP: resolved; not probed)")


def check_numba_cache() -> Check:
    """numba can write its cache of compiled kernels (else each start compiles them again, some 10 s)."""
    try:
        import numba  # noqa: F401
    except ModuleNotFoundError:
        return Check("numba cache", True, "numba not installed (acrov[compiled]): the batches run the Python engine")
    import acrov_core.closed_loop as closed_loop
    from acrov_core.numba_cache import cache_root

    # Our cache folder (NUMBA_CACHE_DIR's or the user's: acrov_core/numba_cache.py), else numba's beside the module.
    folders = [cache_root(), Path(closed_loop.__file__).parent / "__pycache__"]
    errors = []
    for folder in folders:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=folder, prefix=".acrov-doctor-"):
                pass
        except OSError as exc:
            errors.append(f"{folder}: {exc.strerror or exc}")
            continue
        return Check("numba cache", True, str(folder))
    return Check("numba cache", False, "; ".join(errors),
                 "set NUMBA_CACHE_DIR to a writable folder (e.g. ~/.cache/acrov-numba) in acrov's environment "
                 "(the service unit sets it)")


def check_clock(*, now: Callable[[], float] = time.time) -> Check:
    """The clock is after this release's date and, where ``timedatectl`` tells, synchronised."""
    t = now()
    if t < EARLIEST_SANE_CLOCK:
        return Check("clock", False, f"{time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime(t))} UTC is before 2026",
                     "set the clock (sudo timedatectl set-time 'YYYY-MM-DD HH:MM:SS', or enable NTP: sudo "
                     "timedatectl set-ntp true); a Raspberry Pi without network has no clock at boot: add an RTC "
                     "or sync it from the pilot's laptop")
    synced = _ntp_synchronised()
    shown = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(t)) + " UTC"
    if synced is False:
        return Check("clock", False, f"{shown}, not synchronised (timedatectl)",
                     "enable NTP (sudo timedatectl set-ntp true) or sync from the laptop; recordings are named and "
                     "dated by this clock")
    return Check("clock", True, shown + ("" if synced is None else ", synchronised"))


def _ntp_synchronised() -> bool | None:
    exe = shutil.which("timedatectl")
    if exe is None:
        return None
    try:
        out = subprocess.run([exe, "show", "-p", "NTPSynchronized", "--value"], capture_output=True, text=True,
                             timeout=3, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    value = out.stdout.strip()
    return {"yes": True, "no": False}.get(value)


def run_checks(settings: Settings) -> list[Check]:
    """Every check of ``acrov doctor`` for these settings, in order."""
    checks = check_data_dir(settings.data_dir, min_free_bytes=int(settings.disk_warn_free_mb * 1e6))
    host = "0.0.0.0" if settings.host in ("", "0.0.0.0") else settings.host
    checks.append(check_port(host, settings.port, what="HTTP", flag="--port"))
    if settings.viser_port:
        checks.append(check_port(settings.scene_host, settings.viser_port, what="3D scene", flag="--viser-port"))
    if settings.foxglove_port:
        checks.append(check_port(host, settings.foxglove_port, what="Foxglove", flag="--foxglove-port"))
    if settings.serial_device:
        checks.append(check_serial(settings.serial_device))
    if settings.thrusters_url:
        checks.append(check_udp_target(settings.thrusters_url, what="power stage"))
    if settings.camera_url:
        checks.append(check_url(settings.camera_url, what="camera"))
    for endpoint in settings.mavlink:
        if endpoint.startswith("tcp:"):
            checks.append(check_url(endpoint, what="MAVLink " + endpoint))
        elif endpoint.startswith(("tcpin:", "udpin:")):
            kind, rest = endpoint.split(":", 1)
            mav_host, _, mav_port = rest.rpartition(":")
            if kind == "tcpin":
                checks.append(check_port(mav_host or "0.0.0.0", int(mav_port), what="MAVLink " + endpoint,
                                         flag="--mavlink"))
        else:
            checks.append(check_udp_target(endpoint, what="MAVLink " + endpoint))
    checks.append(check_numba_cache())
    checks.append(check_clock())
    return checks


def _cmd_doctor(args: argparse.Namespace) -> int:
    from .settings_flags import load_settings

    settings, _, _, _ = load_settings(args)
    checks = run_checks(settings)
    if args.json:
        sys.stdout.write(json.dumps([asdict(c) for c in checks]) + "\n")
    else:
        for c in checks:
            print(f"{'ok  ' if c.ok else 'FAIL'} {c.name}: {c.detail}")
            if not c.ok:
                print(f"     fix: {c.fix}")
        failed = sum(not c.ok for c in checks)
        print(f"{len(checks) - failed} of {len(checks)} checks pass" + ("" if not failed else
              f"; fix the {failed} above"))
    return 0 if all(c.ok for c in checks) else 1


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``acrov doctor`` (the settings' flags as ``acrov serve`` has them)."""
    from .settings_flags import add_settings_flags

    doctor = sub.add_parser("doctor", allow_abbrev=False,
                            help="check a field install (data folder, ports, serial permissions, camera, "
                                 "MAVLink, numba cache, clock), each failure with its fix")
    doctor.add_argument("--config", default=None, metavar="FILE", help="the TOML file (default: $ACROV_CONFIG)")
    doctor.add_argument("--json", action="store_true", help="one JSON list of {name, ok, detail, fix}")
    add_settings_flags(doctor)
    doctor.set_defaults(func=_cmd_doctor)
