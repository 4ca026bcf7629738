"""Operator-server benchmark (not a test): loop jitter and command-to-telemetry latency on loopback.

Starts ``acrov serve`` in a subprocess with the loop at ``--rate`` Hz, connects ``--clients``
WebSocket clients each asking for ``--rate`` frames per second, and for ``--seconds`` sends
``PUT /api/setpoint`` ten times a second. Reports:

- loop period jitter p50/p99: |actual - nominal period| of the control loop (the server's own
  wall-clock figures over the measured window, GET /api/health?window_s=);
- command-to-telemetry latency p50/p99: from just before sending PUT /api/setpoint to the
  arrival of the first frame whose reference shows the new setpoint (its target, set from
  that very period on: the shaped reference starts moving in the same frame).

Run: ``.venv/bin/python benchmarks/server_bench.py`` (or ``acrov bench-server``).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import websockets

TOKEN = "server-bench-token-0123"


def _percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    s = sorted(values)
    return s[min(len(s) - 1, max(0, int(round(q / 100 * (len(s) - 1)))))]


def start_server(rate: float, runs: Path) -> tuple[subprocess.Popen[str], str]:
    exe = Path(sys.executable).with_name("acrov")
    cmd = [str(exe) if exe.exists() else "acrov", "serve", "--port", "0", "--viser-port", "0", "--rate", f"{rate:g}",
           "--runs", str(runs)]
    env = {**os.environ, "ACROV_TOKEN": TOKEN}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    deadline = time.monotonic() + 30
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        m = re.search(r"console:\s+(http://[^/]+)/", line)
        if m:
            return proc, m.group(1)
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise RuntimeError("the server did not start")


async def _consumer(url: str, rate: float, counts: list[int], index: int, stop: asyncio.Event,
                    watch: dict[str, Any] | None) -> None:
    async with websockets.connect(f"{url}/ws/telemetry?rate={rate:g}", max_size=None) as ws:
        while not stop.is_set():
            try:
                message = await asyncio.wait_for(ws.recv(), timeout=1.0)
            except asyncio.TimeoutError:
                continue
            counts[index] += 1
            if watch is not None:
                target = watch.get("target")
                if target is not None and f'"target_depth_m":{target!r}' in message:
                    watch["latencies"].append(time.perf_counter() - watch["sent"])
                    watch["target"] = None
                watch["last"] = message


async def run(rate: float, clients: int, seconds: float, url: str) -> dict[str, Any]:
    ws_url = url.replace("http", "ws", 1)
    stop = asyncio.Event()
    counts = [0] * clients
    watch: dict[str, Any] = {"target": None, "sent": 0.0, "latencies": [], "missed": 0}
    tasks = [asyncio.create_task(_consumer(ws_url, rate, counts, i, stop, watch if i == 0 else None))
             for i in range(clients)]
    async with httpx.AsyncClient(base_url=url, headers={"Authorization": f"Bearer {TOKEN}"}) as http:
        await asyncio.sleep(1.0)  # all clients connected and streaming
        t0 = time.perf_counter()
        depth = 0.30
        while time.perf_counter() - t0 < seconds:
            if watch["target"] is not None:
                watch["missed"] += 1
            depth = 0.31 if depth == 0.30 else 0.30
            watch["target"] = depth
            watch["sent"] = time.perf_counter()
            response = await http.put("/api/setpoint", json={"depth_m": depth})
            response.raise_for_status()
            await asyncio.sleep(0.1)
        await asyncio.sleep(0.2)
        health = (await http.get("/api/health", params={"window_s": seconds})).json()
        last = json.loads(watch["last"] + "") if watch.get("last") else {}
    stop.set()
    await asyncio.gather(*tasks, return_exceptions=True)
    lat_ms = [x * 1e3 for x in watch["latencies"]]
    return {
        "rate_hz": rate, "clients": clients, "seconds": seconds,
        "jitter_p50_ms": health["jitter_p50_ms"], "jitter_p99_ms": health["jitter_p99_ms"],
        "tick_p99_ms": health["tick_p99_ms"], "overruns": health["overruns"], "steps": health["steps"],
        "latency_p50_ms": _percentile(lat_ms, 50), "latency_p99_ms": _percentile(lat_ms, 99),
        "latency_samples": len(lat_ms), "latency_missed": watch["missed"],
        "frames_per_client_per_s": sum(counts) / clients / (seconds + 1.2),
        "dropped_client0": last.get("dropped"),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=100.0, help="loop and client rate [Hz]")
    parser.add_argument("--clients", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        proc, url = start_server(args.rate, Path(tmp))
        try:
            figures = asyncio.run(run(args.rate, args.clients, args.seconds, url))
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
    if args.json:
        print(json.dumps(figures))
    else:
        print(f"loop {figures['rate_hz']:g} Hz, {figures['clients']} WebSocket clients at {figures['rate_hz']:g} Hz, "
              f"{figures['seconds']:g} s on loopback")
        print(f"  loop period jitter:          p50 {figures['jitter_p50_ms']:.3f} ms, p99 {figures['jitter_p99_ms']:.3f} ms"
              f" (tick p99 {figures['tick_p99_ms']:.3f} ms, {figures['overruns']} overruns in {figures['steps']} steps)")
        print(f"  command-to-telemetry latency: p50 {figures['latency_p50_ms']:.1f} ms, p99 "
              f"{figures['latency_p99_ms']:.1f} ms ({figures['latency_samples']} setpoints, "
              f"{figures['latency_missed']} not seen)")
        print(f"  frames per client per second: {figures['frames_per_client_per_s']:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
