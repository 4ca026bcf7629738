"""``python -m benchmarks.hostile_load``: run the benchmark and print (or --json) the figures."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

from acrov_core.jsonable import jsonable

from .camera import camera_delta, camera_figures, camera_line, start_camera
from .common import MB, SetupError, start_server, stop_server
from .attackers import Attackers, Doors
from .report import report, server_log
from .measure import measure
from .slots import measure_slots, slot_lines

__all__ = ['main', 'run']

def run(seconds: float, rate: float, *, doors: str = "web", camera: str | None = None) -> dict[str, Any]:
    log_lines: Counter[str] = Counter()
    cam = start_camera(camera) if camera else None
    try:
        result = _run(seconds, rate, doors, log_lines, camera_url=cam[1] if cam else None)
    finally:
        if cam is not None:
            cam[0].kill()
            cam[0].wait()
    stderr_mb = log_lines.pop("stderr bytes", 0) / MB
    return {**result, "server_log": dict(log_lines), "server_stderr_mb": stderr_mb}


def _run(seconds: float, rate: float, doors: str, log_lines: Counter[str], *,
         camera_url: str | None = None) -> dict[str, Any]:
    if doors == "slots":
        return _run_slots(seconds, rate, log_lines)
    with tempfile.TemporaryDirectory(prefix="acrov-hostile-") as tmp:
        server = start_server(rate, Path(tmp), doors=doors == "all", camera_url=camera_url)
        attackers: Attackers | None = None
        try:
            where = Doors(server.url, server.port, server.foxglove_port, server.mavlink_port, period_ms=1e3 / rate)
            attackers = Attackers.spawn(where, seconds)
            attackers.wait_ready()
            cam0, t0 = camera_figures(server.url), time.monotonic()
            measured = asyncio.run(measure(server, attackers, where, seconds))
            cam1, t1 = camera_figures(server.url), time.monotonic()
            return {"rate_hz": rate, "door_mode": doors, "camera": camera_delta(cam0, cam1, t1 - t0), **measured}
        finally:
            if attackers is not None:
                attackers.end()
            stop_server(server.proc)
            log_lines.update(server_log(server.stderr_path))
            with contextlib.suppress(OSError):
                log_lines["stderr bytes"] = server.stderr_path.stat().st_size


def _run_slots(seconds: float, rate: float, log_lines: Counter[str]) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="acrov-hostile-") as tmp:
        server = start_server(rate, Path(tmp))
        try:
            return {"rate_hz": rate, "door_mode": "slots", "slots": measure_slots(server, seconds, rate)}
        finally:
            stop_server(server.proc)
            log_lines.update(server_log(server.stderr_path))
            with contextlib.suppress(OSError):
                log_lines["stderr bytes"] = server.stderr_path.stat().st_size


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="length of the attack [s] (default 30)")
    parser.add_argument("--rate", type=float, default=10.0, help="the server's control rate [Hz] (default 10)")
    parser.add_argument("--doors", choices=("web", "all", "slots"), default="web",
                        help="web: the REST and WebSocket attacks (default; the figures of docs/server.md); all: "
                             "also the live Foxglove server (--foxglove-port 0) and a MAVLink endpoint "
                             "(--mavlink udpin:127.0.0.1:0), attacked from three more processes; slots: the "
                             "slot-exhaustion families from 127.0.0.2, each for --seconds (issue 27)")
    parser.add_argument("--camera", default=None, metavar="WxH@FPS",
                        help="also a camera recorded by the server (acrov camera-test, e.g. 1280x720@15): prints the "
                             "recorder's CPU share and its capture latency")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    args = parser.parse_args(argv)
    if not 1.0 <= args.seconds <= 3600:
        parser.error("--seconds must be within [1, 3600]")
    signal.signal(signal.SIGTERM, _interrupt)  # clean up on a plain kill too, as on Ctrl-C
    try:
        f = run(args.seconds, args.rate, doors=args.doors, camera=args.camera)
    except SetupError as exc:
        print(f"hostile_load: set-up failed: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hostile_load: interrupted (the server and the attackers were stopped)", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(jsonable(f)))
    else:
        print("\n".join(slot_lines(f["slots"])) if args.doors == "slots" else report(f))
        if f.get("camera"):
            print(camera_line(args.camera, f["camera"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
