"""The ArduSub backend's latency: a vehicle sample (ATTITUDE) to the RC override that answers it.

Spawns ``acrov emulate --protocol ardusub`` and ``acrov serve --backend ardusub`` (10 Hz, real time,
the BlueROV2 Heavy), arms the vehicle and holds 1 m in auto depth and pitch for ``--seconds``, then
prints, from the server's own ``/api/health`` over the measured window (after a warm-up):

- the server-side time from an ATTITUDE's arrival (read by the link's thread) to the
  RC_CHANNELS_OVERRIDE computed from it being sent: p50, p99, max;
- the loop's jitter, the periods without a new sample, the largest asked-vs-commanded thrust
  difference (from SERVO_OUTPUT_RAW) at the end.

Target: latency p99 < 5 ms. Run: ``.venv/bin/python benchmarks/ardusub_latency.py [--seconds 30] [--json]``.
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

from acrov_server.testing import spawn_ardusub_emulator, spawn_server

TOKEN = "ardusub-bench-token-0123456789"
WARM_UP_S = 5.0


def measure(seconds: float) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="acrov-ardusub-bench-") as tmp:
        folder = Path(tmp)
        emulator = spawn_ardusub_emulator(folder)
        try:
            server = spawn_server(folder, "--backend", "ardusub", "--vehicle", emulator.vehicle, "--plant",
                                  "bluerov2-heavy", "--scenario", "bluerov2-nominal", token=TOKEN)
            try:
                with httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {TOKEN}"},
                                  timeout=10.0) as api:
                    api.post("/api/manual", json={}).raise_for_status()
                    api.post("/api/arm").raise_for_status()
                    api.put("/api/mode", json={"active": "auto"}).raise_for_status()
                    api.put("/api/setpoint", json={"depth_m": 1.0, "pitch_rad": 0.0}).raise_for_status()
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
        "seconds": seconds, "samples": link["received"] - start["received"],
        "stale_periods": link["stale_periods"] - start["stale_periods"],
        "overrides": link["thrust_sent"] - start["thrust_sent"],
        "latency_p50_ms": health["link_latency_p50_ms"], "latency_p99_ms": health["link_latency_p99_ms"],
        "latency_max_ms": health["link_latency_max_ms"], "jitter_p99_ms": health["jitter_p99_ms"],
        "thrust_error_n": link["thrust_error_n"], "vehicle_armed": link["vehicle_armed"],
        "load": os.getloadavg()[0],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    r = measure(args.seconds)
    if args.json:
        print(json.dumps(r))
        return 0
    print(f"ArduSub backend on the emulated BlueROV2 Heavy, 10 Hz, {r['seconds']:g} s (load {r['load']:.1f})")
    print(f"  ATTITUDE samples {r['samples']}, overrides sent {r['overrides']}, periods without a new sample "
          f"{r['stale_periods']}; vehicle armed {r['vehicle_armed']}")
    print(f"  ATTITUDE arrival -> RC_CHANNELS_OVERRIDE sent: p50 {r['latency_p50_ms']:.2f} ms, "
          f"p99 {r['latency_p99_ms']:.2f} ms, max {r['latency_max_ms']:.2f} ms (target p99 < 5 ms)")
    print(f"  loop jitter p99 {r['jitter_p99_ms']:.2f} ms; asked - commanded thrust (SERVO_OUTPUT_RAW) at the "
          f"end: {r['thrust_error_n']:.3f} N")
    return 0 if r["latency_p99_ms"] is not None and r["latency_p99_ms"] < 5.0 else 1


if __name__ == "__main__":
    sys.exit(main())
