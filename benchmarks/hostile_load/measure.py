"""The measuring side: telemetry readers, E-STOPs, the attack window and the figures."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import os
import socket
import struct
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import httpx
import websockets
from websockets.asyncio.client import connect as ws_connect

from .common import AUTH, BIG_POINTS, ESTOP_EVERY_S, HOST, MB, Server, SetupError, WARMUP_S, http_client, median, number, percentile, tree_rss_mb
from .attackers import Attackers, Doors, _foxglove_client, _subscribe_on_advertise
from .report import targets

__all__ = ['EstopSample', 'FrameReader', 'Window', 'arm', 'estop_once', 'estop_times', 'figures', 'foxglove_check', 'get_health', 'mavlink_check', 'measure', 'udp_drops', 'upload_big_trajectory']

def _flying(frame: dict[str, Any] | None) -> bool:
    """Auto depth engaged and a thruster pushing: an e-stop now is a real transition to zero thrust."""
    if not frame:
        return False
    mode = frame.get("mode") or {}
    thrust = [abs(x) for x in frame.get("thrust_n") or [] if isinstance(x, (int, float))]
    armed = frame.get("armed", True) is not False  # older servers have no ``armed``
    return (armed and mode.get("active") not in (None, "estop") and bool(mode.get("auto_depth"))
            and max(thrust, default=0) > 0.01)


class FrameReader:
    """A telemetry reader in this process: keeps (seq, wall) of each frame and notes the first e-stop frame."""

    def __init__(self, ws_url: str, rate: float) -> None:
        self.url = f"{ws_url}/ws/telemetry?rate={rate:g}"
        self.frames: list[tuple[int, float]] = []
        self.latest: dict[str, Any] | None = None
        self.max_dropped = 0
        self.reconnects = 0
        self.estop_seen = asyncio.Event()
        self.estop_arrival = 0.0
        self._waiting = False

    def expect_estop(self) -> None:
        self.estop_seen.clear()
        self._waiting = True

    def _on_frame(self, text: str | bytes) -> None:
        arrival = time.perf_counter()
        frame = json.loads(text)
        self.latest = frame
        if isinstance(frame.get("seq"), int) and isinstance(frame.get("wall"), (int, float)):
            if len(self.frames) < 1_000_000:
                self.frames.append((frame["seq"], float(frame["wall"])))
        self.max_dropped = max(self.max_dropped, int(frame.get("dropped") or 0))
        if self._waiting and (frame.get("mode") or {}).get("active") == "estop":
            self._waiting = False
            self.estop_arrival = arrival
            self.estop_seen.set()

    async def run(self, stop: asyncio.Event, max_connects: int = 20) -> None:
        for _ in range(max_connects):
            try:
                async with ws_connect(self.url, proxy=None, compression=None, max_size=None, open_timeout=10,
                                      ping_interval=None, close_timeout=1, additional_headers=AUTH) as ws:
                    while not stop.is_set():
                        try:
                            self._on_frame(await asyncio.wait_for(ws.recv(), 0.5))
                        except TimeoutError:
                            continue
                    return
            except (websockets.WebSocketException, OSError, TimeoutError, ValueError):
                self.reconnects += 1
                await asyncio.sleep(0.2)
                if stop.is_set():
                    return

    def gaps_ms(self, since_wall: float, until_wall: float) -> list[float]:
        """Time between consecutive periods (frames of consecutive seq) within the window [ms]."""
        frames = [f for f in self.frames if since_wall <= f[1] <= until_wall]
        return [(b[1] - a[1]) * 1e3 for a, b in zip(frames, frames[1:]) if b[0] == a[0] + 1]


async def get_health(http: httpx.AsyncClient,
                     window_s: float | None = None) -> tuple[dict[str, Any] | None, float, float]:
    """GET /api/health: (answer or None, wall time at the request's midpoint, round trip [s])."""
    params = {"window_s": f"{min(1e5, max(0.001, window_s)):.3f}"} if window_s else None
    t0, w0 = time.perf_counter(), time.time()
    try:
        response = await http.get("/api/health", params=params)
        data = response.json() if response.status_code == 200 else None
    except (httpx.HTTPError, ValueError):
        data = None
    rtt = time.perf_counter() - t0
    return (data if isinstance(data, dict) else None), w0 + rtt / 2, rtt


async def arm(http: httpx.AsyncClient, reader: FrameReader, wait_s: float = 2.0) -> bool:
    """Re-arm (manual) and hold 0.3 m in auto depth; True once a frame shows it flying with thrust."""
    with contextlib.suppress(httpx.HTTPError):
        await http.put("/api/mode", json={"active": "manual"})
        await http.put("/api/setpoint", json={"depth_m": 0.3})
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        if _flying(reader.latest):
            return True
        await asyncio.sleep(0.05)
    return False


async def upload_big_trajectory(http: httpx.AsyncClient) -> dict[str, Any]:
    """POST the 100 000-point trajectory (0.1 s apart, a slow sine between 0.15 and 0.75 m): feasible."""
    points = [{"t_s": round(i * 0.1, 1), "depth_m": round(0.45 + 0.3 * math.sin(2 * math.pi * i * 0.1 / 2000), 5),
               "pitch_rad": 0.0} for i in range(BIG_POINTS)]
    body = json.dumps({"name": "big", "points": points}, separators=(",", ":")).encode()
    t0 = time.perf_counter()
    try:
        response = await http.post("/api/trajectories", content=body, timeout=60.0,
                                   headers={"Content-Type": "application/json"})
        status: int | str = response.status_code
    except httpx.HTTPError as exc:
        status = type(exc).__name__
    return {"status": status, "points": BIG_POINTS, "mb": len(body) / MB, "s": time.perf_counter() - t0}


@dataclass
class EstopSample:
    e2e_ms: float | None  # just before the POST to the first e-stop frame here
    loop_ms: float | None  # the server's own figure
    status: int | str
    flying_before: bool


async def estop_once(http: httpx.AsyncClient, reader: FrameReader, flying: bool) -> EstopSample:
    reader.expect_estop()
    sent = time.perf_counter()
    post = asyncio.create_task(http.post("/api/estop"))
    try:
        await asyncio.wait_for(reader.estop_seen.wait(), 3.0)
        e2e_ms: float | None = (reader.estop_arrival - sent) * 1e3
    except TimeoutError:
        e2e_ms = None
    try:
        status: int | str = (await asyncio.wait_for(post, 5.0)).status_code
    except (httpx.HTTPError, TimeoutError) as exc:
        status = type(exc).__name__
    # Only once the e-stop period was seen is the server's figure this e-stop's, not the last one's.
    health = (await get_health(http))[0] if e2e_ms is not None else None
    return EstopSample(e2e_ms, number(health, "estop_latency_ms"), status, flying)


async def _sample_rss(pid: int, peak: list[float], stop: asyncio.Event) -> None:
    while not stop.is_set():
        rss = tree_rss_mb(pid)
        if rss is not None:
            peak[0] = max(peak[0], rss)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), 0.5)


def estop_times(seconds: float) -> list[float]:
    """When, after the window's start, to e-stop: after a warm-up, every 5 s, with 1 s left to see it."""
    first = min(3.0, seconds / 4)
    return [t for t in (first + k * ESTOP_EVERY_S for k in range(1000)) if t <= seconds - 1.0]


async def _estop_schedule(http: httpx.AsyncClient, reader: FrameReader, start: float,
                          seconds: float) -> list[EstopSample]:
    samples: list[EstopSample] = []
    for at in estop_times(seconds):
        await asyncio.sleep(max(0.0, start + at - time.monotonic()))
        flying = _flying(reader.latest) or await arm(http, reader, wait_s=1.0)
        samples.append(await estop_once(http, reader, flying))
        await arm(http, reader, wait_s=0.0)  # flying again well before the next one
    await asyncio.sleep(max(0.0, start + seconds - time.monotonic()))
    return samples


def udp_drops(port: int) -> int | None:
    """Datagrams the kernel dropped at the UDP socket bound to 127.0.0.1:``port`` (its receive buffer full)."""
    want = f"{socket.htonl(0x7F000001):08X}:{port:04X}"  # /proc/net/udp's address as the kernel stores it
    try:
        lines = Path("/proc/net/udp").read_text().splitlines()[1:]
    except OSError:
        return None
    for line in lines:
        cols = line.split()
        if len(cols) >= 13 and cols[1] == want:
            return int(cols[-1])
    return None


async def foxglove_check(port: int, timeout_s: float = 5.0) -> dict[str, Any]:
    """A fresh Foxglove client under attack: connect, subscribe to everything, time to the first /vehicle/state."""
    t0 = time.perf_counter()
    try:
        async with asyncio.timeout(timeout_s), _foxglove_client(port) as ws:
            topics: dict[int, str] = {}
            while True:
                message = await ws.recv()
                if isinstance(message, str):
                    await _subscribe_on_advertise(ws, message, topics)
                elif message[:1] == b"\x01" and topics.get(struct.unpack_from("<I", message, 1)[0]) == "/vehicle/state":
                    return {"first_state_ms": (time.perf_counter() - t0) * 1e3}
    except (websockets.WebSocketException, OSError, TimeoutError, ValueError) as exc:
        return {"first_state_ms": None, "error": type(exc).__name__}


def mavlink_check(port: int, timeout_s: float = 5.0) -> dict[str, Any]:
    """A fresh unsigned ground station under attack: HEARTBEATs every 0.5 s, time to the first HEARTBEAT back."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.1)
    t0 = next_beat = time.perf_counter()
    try:
        while time.perf_counter() - t0 < timeout_s:
            if time.perf_counter() >= next_beat:
                sock.sendto(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav), (HOST, port))
                next_beat += 0.5
            try:
                data = sock.recv(65535)
                messages = mav.parse_buffer(data) or []
            except (TimeoutError, OSError):
                continue
            except Exception:  # noqa: BLE001 - pymavlink's MAVError on a datagram it cannot parse
                continue
            if any(m.get_type() == "HEARTBEAT" for m in messages):
                return {"answered_ms": (time.perf_counter() - t0) * 1e3}
        return {"answered_ms": None}
    finally:
        sock.close()


async def _door_checks(doors: Doors, at: float) -> dict[str, Any]:
    """Halfway through the attack: does each extra door still serve a newcomer?"""
    await asyncio.sleep(max(0.0, at - time.monotonic()))
    out: dict[str, Any] = {}
    if doors.foxglove_port:
        out["foxglove"] = await foxglove_check(doors.foxglove_port)
    if doors.mavlink_port:
        out["mavlink"] = await asyncio.to_thread(mavlink_check, doors.mavlink_port)
    return out


@dataclass
class Window:
    """The attack window as this process saw it."""

    h0: dict[str, Any] | None
    h1: dict[str, Any] | None
    wall0: float
    wall1: float
    rtt_s: float
    estops: list[EstopSample]
    udp_drops: tuple[int | None, int | None] = (None, None)  # at the MAVLink socket, before and after
    checks: dict[str, Any] = field(default_factory=dict)  # the doors' newcomers, halfway


async def _attack_window(http: httpx.AsyncClient, estop_reader: FrameReader, attackers: Attackers,
                         seconds: float, doors: Doors) -> Window:
    drops0 = udp_drops(doors.mavlink_port) if doors.mavlink_port else None
    attackers.go.set()
    start = time.monotonic()
    checks = asyncio.create_task(_door_checks(doors, start + seconds / 2))
    h0, wall0, rtt0 = await get_health(http)
    estops = await _estop_schedule(http, estop_reader, start, seconds)
    h1, wall1, rtt1 = await get_health(http, window_s=time.time() - wall0)
    drops1 = udp_drops(doors.mavlink_port) if doors.mavlink_port else None
    return Window(h0, h1, wall0, wall1, rtt0 + rtt1, estops, (drops0, drops1), await checks)


async def _set_up(http: httpx.AsyncClient, estop_reader: FrameReader) -> dict[str, Any]:
    if (await get_health(http))[0] is None:
        raise SetupError("GET /api/health does not answer")
    upload = await upload_big_trajectory(http)
    if not await arm(http, estop_reader, wait_s=5.0):
        raise SetupError("the vehicle does not fly after PUT /api/mode and PUT /api/setpoint")
    await asyncio.sleep(WARMUP_S)
    return upload


async def measure(server: Server, attackers: Attackers, doors: Doors, seconds: float) -> dict[str, Any]:
    stop = asyncio.Event()
    ws_url = server.url.replace("http", "ws", 1)
    gap_reader, estop_reader = FrameReader(ws_url, 50.0), FrameReader(ws_url, 50.0)
    tasks = [asyncio.create_task(r.run(stop)) for r in (gap_reader, estop_reader)]
    pid = server.proc.pid
    try:
        async with http_client(server.url, AUTH, timeout=5.0) as http:
            upload = await _set_up(http, estop_reader)
            rss_before, load_before = tree_rss_mb(pid), os.getloadavg()
            peak = [rss_before or 0.0]
            tasks.append(asyncio.create_task(_sample_rss(pid, peak, stop)))
            window = await _attack_window(http, estop_reader, attackers, seconds, doors)
            load_after = os.getloadavg()
            attackers.stop.set()
            attacks = await asyncio.to_thread(attackers.collect, 40.0)
            await asyncio.sleep(1.0)  # let the server settle after the attackers left
            rss_after = tree_rss_mb(pid)
    finally:
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)
    return figures(server_window=window, gap_reader=gap_reader, estop_reader=estop_reader, seconds=seconds,
                   upload=upload, rss=(rss_before, peak[0], rss_after), load=(load_before, load_after),
                   attacks=attacks, doors=doors)


# --- figures, targets, report ------------------------------------------------------------

def _beyond(gap_ms: float | None, period_ms: float | None) -> float | None:
    """How much longer than the nominal period a gap is [ms] (what the gap targets bound)."""
    return None if gap_ms is None or period_ms is None else max(0.0, gap_ms - period_ms)


def _gap_figures(h1: dict[str, Any] | None, frame_gaps: list[float], period_ms: float | None) -> dict[str, Any]:
    """Tick gaps (time between period starts): the server's, else those the telemetry frames show."""
    server = number(h1, "gap_p99_ms") is not None or number(h1, "gap_max_ms") is not None
    p99 = number(h1, "gap_p99_ms") if server else percentile(frame_gaps, 99)
    worst = number(h1, "gap_max_ms") if server else max(frame_gaps, default=None)
    return {"gap_source": "server" if server else "telemetry frames", "gap_p99_ms": p99, "gap_max_ms": worst,
            "gap_beyond_p99_ms": _beyond(p99, period_ms), "gap_beyond_max_ms": _beyond(worst, period_ms),
            "frames_gap_p99_ms": percentile(frame_gaps, 99), "frames_gap_max_ms": max(frame_gaps, default=None),
            "frames_gap_samples": len(frame_gaps)}


def _refused(w: Window) -> dict[str, int] | None:
    """Requests the server says it refused before reading their body, during the window (by status)."""
    r0, r1 = (w.h0 or {}).get("refused"), (w.h1 or {}).get("refused")
    if not isinstance(r1, dict):
        return None
    r0 = r0 if isinstance(r0, dict) else {}
    return {str(k): int(v) - int(r0.get(k, 0)) for k, v in r1.items() if isinstance(v, int)}


def _loop_figures(w: Window, gap_reader: FrameReader) -> dict[str, Any]:
    period_s, scale = number(w.h0, "period_s"), number(w.h0, "time_scale") or 1.0
    period_wall = period_s / scale if period_s else None
    s0, s1 = number(w.h0, "steps"), number(w.h1, "steps")
    ids = [(h or {}).get("instance_id") for h in (w.h0, w.h1)]
    restarted = None not in ids and ids[0] != ids[1]  # steps of two instances do not subtract
    elapsed = w.wall1 - w.wall0
    due = elapsed / period_wall if period_wall else None
    run = s1 - s0 if s0 is not None and s1 is not None and not restarted else None
    return {
        "period_wall_ms": period_wall * 1e3 if period_wall else None, "window_s": elapsed,
        "periods_run": run, "periods_due": due,
        "periods_pct": 100 * run / due if run is not None and due else None,
        "periods_uncertainty": w.rtt_s / 2 / period_wall if period_wall else None,
        "overruns": (number(w.h1, "overruns") or 0) - (number(w.h0, "overruns") or 0) if w.h1 and w.h0 else None,
        "jitter_p50_ms": number(w.h1, "jitter_p50_ms"), "jitter_p99_ms": number(w.h1, "jitter_p99_ms"),
        **_gap_figures(w.h1, gap_reader.gaps_ms(w.wall0, w.wall1), period_wall * 1e3 if period_wall else None),
        "reader_max_dropped": gap_reader.max_dropped,
        "server_status": (w.h1 or {}).get("status"), "server_refused": _refused(w),
        "server_instance_ids": ids, "server_restarted": restarted,
    }


def _estop_figures(estops: list[EstopSample]) -> dict[str, Any]:
    e2e = [s.e2e_ms for s in estops if s.e2e_ms is not None]
    loop = [s.loop_ms for s in estops if s.loop_ms is not None]
    return {"estops": len(estops), "estop_seen": len(e2e),
            "estop_flying_before": sum(s.flying_before for s in estops),
            "estop_status": dict(Counter(str(s.status) for s in estops)),
            "estop_loop_max_ms": max(loop, default=None), "estop_loop_median_ms": median(loop),
            "estop_e2e_max_ms": max(e2e, default=None), "estop_e2e_median_ms": median(e2e),
            "estop_samples": [asdict(s) for s in estops]}


def _mavlink_endpoint(health: dict[str, Any] | None) -> dict[str, Any]:
    endpoints = (health or {}).get("mavlink") or []
    return endpoints[0] if endpoints and isinstance(endpoints[0], dict) else {}


def _door_figures(w: Window, doors: Doors) -> dict[str, Any]:
    """The extra doors' own view: the MAVLink endpoint's counters over the window, the kernel's drops, the checks."""
    e0, e1 = _mavlink_endpoint(w.h0), _mavlink_endpoint(w.h1)
    counters = {k: v - int(e0.get(k, 0)) for k, v in e1.items()
                if isinstance(v, int) and not isinstance(v, bool)}
    d0, d1 = w.udp_drops
    return {"foxglove_port": doors.foxglove_port, "mavlink_port": doors.mavlink_port,
            "mavlink_endpoint": counters, "mavlink_peers_after": len(e1.get("peers") or []),
            "mavlink_kernel_drops": d1 - d0 if d0 is not None and d1 is not None else None, "checks": w.checks}


def figures(*, server_window: Window, gap_reader: FrameReader, estop_reader: FrameReader, seconds: float,
            upload: dict[str, Any], rss: tuple[float | None, float, float | None],
            load: tuple[tuple[float, float, float], tuple[float, float, float]], attacks: dict[str, Any],
            doors: Doors) -> dict[str, Any]:
    before, peak, after = rss
    out: dict[str, Any] = {"seconds": seconds, **_loop_figures(server_window, gap_reader),
                           **_estop_figures(server_window.estops),
                           "rss_before_mb": before, "rss_peak_mb": peak, "rss_after_mb": after,
                           "rss_growth_mb": after - before if before is not None and after is not None else None,
                           "load_before": list(load[0]), "load_after": list(load[1]), "cpus": os.cpu_count(),
                           "upload": upload, "estop_reader_reconnects": estop_reader.reconnects,
                           "attacks": attacks}
    if doors.foxglove_port or doors.mavlink_port:
        out["doors"] = _door_figures(server_window, doors)
    out["targets"] = targets(out)
    return out


