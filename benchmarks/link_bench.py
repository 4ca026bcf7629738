"""The hardware link's latency and the loop's jitter, on the emulated link.

Spawns ``acrov emulate`` and ``acrov serve --backend hardware`` (10 Hz, real time), arms the
vehicle and holds 0.4 m in auto depth for ``--seconds``, then prints, from the server's own
``/api/health`` over the measured window (after a warm-up):

- the server-side time from a sensor packet's arrival (its bytes read from the serial
  device) to the thrust datagram computed from it being sent: p50, p99, max;
- the loop's jitter (|period - nominal|, p50 and p99), the longest gap between periods and
  the p99 of a period's own work; the periods without a new packet.

Target: latency p99 < 5 ms. Run: ``.venv/bin/python benchmarks/link_bench.py [--seconds 30] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

from acrov_server.testing import spawn_emulator, spawn_hardware_server

TOKEN = "link-bench-token-0123456789"
WARM_UP_S = 5.0


def measure(seconds: float, rate_hz: float) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="acrov-link-bench-") as tmp:
        folder = Path(tmp)
        emulator = spawn_emulator(folder, "--rate", f"{rate_hz:g}")
        try:
            server = spawn_hardware_server(folder, emulator, "--rate", f"{rate_hz:g}", token=TOKEN)
            try:
                with httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {TOKEN}"},
                                  timeout=10.0) as api:
                    api.post("/api/arm").raise_for_status()
                    api.put("/api/setpoint", json={"depth_m": 0.4, "pitch_rad": 0.0}).raise_for_status()
                    time.sleep(WARM_UP_S)
                    start = api.get("/api/health").json()["link"]
                    time.sleep(seconds)
                    health = api.get("/api/health", params={"window_s": seconds}).json()
            finally:
                server.stop()
        finally:
            emulator.stop()
    link = health["link"]
    return {
        "seconds": seconds, "rate_hz": rate_hz,
        "packets": link["accepted"] - start["accepted"], "lost": link["lost"] - start["lost"],
        "stale_periods": link["stale_periods"] - start["stale_periods"],
        "superseded": link["superseded"] - start["superseded"],
        "latency_p50_ms": health["link_latency_p50_ms"], "latency_p99_ms": health["link_latency_p99_ms"],
        "latency_max_ms": health["link_latency_max_ms"], "jitter_p50_ms": health["jitter_p50_ms"],
        "jitter_p99_ms": health["jitter_p99_ms"], "gap_max_ms": health["gap_max_ms"],
        "tick_p99_ms": health["tick_p99_ms"], "loop_priority": health["loop_priority"],
        "load": os.getloadavg()[0],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--rate", type=float, default=10.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    r = measure(args.seconds, args.rate)
    if args.json:
        print(json.dumps(r))
        return 0
    print(f"hardware link on the emulator, {r['rate_hz']:g} Hz, {r['seconds']:g} s (load {r['load']:.1f}, "
          f"loop priority {r['loop_priority']})")
    print(f"  packets {r['packets']}, lost {r['lost']}, periods without a new packet {r['stale_periods']}, "
          f"packets superseded {r['superseded']}")
    print(f"  sensor packet arrival -> thrust datagram sent: p50 {r['latency_p50_ms']:.2f} ms, "
          f"p99 {r['latency_p99_ms']:.2f} ms, max {r['latency_max_ms']:.2f} ms (target p99 < 5 ms)")
    print(f"  loop jitter |period - nominal|: p50 {r['jitter_p50_ms']:.2f} ms, p99 {r['jitter_p99_ms']:.2f} ms; "
          f"longest gap {r['gap_max_ms']:.1f} ms; period's own work p99 {r['tick_p99_ms']:.2f} ms")
    return 0 if r["latency_p99_ms"] is not None and r["latency_p99_ms"] < 5.0 else 1


if __name__ == "__main__":
    sys.exit(main())
