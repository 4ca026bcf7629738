"""MAVLink flood benchmark (not a test): does the control loop keep its period while the MAVLink endpoint is flooded?

Starts a live server in this process (sim backend, ``--rate`` Hz, time scale 1, MAVLink on
``udpin:127.0.0.1:0``), then for ``--seconds`` each: a quiet phase (one signed ground station
sending MANUAL_CONTROL at 25 Hz and a heartbeat at 1 Hz), and a flood phase (the same station,
plus attacker processes sending, as fast as they can to 127.0.0.1, 60 kB datagrams of random
bytes, datagrams of 100 unsigned COMMAND_LONGs, and signed messages with a wrong key, from many
source ports), with between them the same attackers sending to a socket nobody reads (their own
CPU load on the machine, the endpoint not involved). Prints per phase: the loop's tick gaps (p50, p99, max, against the period), its
overruns, the CPU time of the MAVLink thread and of the loop's thread, what the endpoint read,
parsed and dropped, and whether the signed station's arm/disarm was still ACCEPTED at the end.

Run: ``.venv/bin/python benchmarks/mavlink_flood.py [--seconds 10] [--rate 100] [--attackers 2]``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TOKEN = "bench-token-0123456789"


def _attack(port: int, stop_at: float, seed: int) -> None:
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    junk = os.urandom(60_000)
    mav = mavlink2.MAVLink(None, srcSystem=42, srcComponent=1)
    unsigned = b"".join(mav.command_long_encode(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0).pack(mav) for _ in range(100))
    wrong = mavlink2.MAVLink(None, srcSystem=43, srcComponent=1)
    wrong.signing.secret_key, wrong.signing.sign_outgoing, wrong.signing.timestamp = b"w" * 32, True, 1 << 40
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(16)]  # 16 source ports
    i = seed
    while time.monotonic() < stop_at:
        s = socks[i % len(socks)]
        i += 1
        payload = (junk, unsigned, wrong.heartbeat_encode(6, 8, 0, 0, 0).pack(wrong) * 50)[i % 3]
        try:
            s.sendto(payload, ("127.0.0.1", port))
        except OSError:
            pass


def _cpu_s(tid: int | None) -> float:
    if tid is None:
        return float("nan")
    try:
        fields = Path(f"/proc/self/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _tid(name: str) -> int | None:
    for t in threading.enumerate():
        if t.name == name:
            return t.native_id
    return None


def _percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q / 100 * (len(s) - 1))))]


def _phase(name: str, live: Any, gcs: Any, seconds: float, attackers: int, port: int) -> dict[str, Any]:
    """One phase; ``port`` is where the attackers send (the endpoint's, or a socket nobody reads)."""
    loop = live.runtime.loop
    endpoint = live.runtime.mavlink.endpoints[0]
    before = dict(vars(endpoint.counters))
    steps0, overruns0 = loop.stats.steps, loop.stats.overruns
    tids = (_tid("acrov-mavlink"), _tid("acrov-control-loop"))
    cpu0 = [_cpu_s(t) for t in tids]
    started = time.monotonic()
    procs = [multiprocessing.get_context("spawn").Process(target=_attack, args=(port, started + seconds, k))
             for k in range(attackers)]
    for p in procs:
        p.start()
    next_beat = started
    while time.monotonic() < started + seconds:
        now = time.monotonic()
        gcs.mav.manual_control_send(1, 0, 0, 500, 0, 0)
        if now >= next_beat:
            gcs.heartbeat()
            next_beat = now + 1.0
        time.sleep(0.04)
    for p in procs:
        p.join(timeout=10)
    elapsed = time.monotonic() - started
    steps, overruns = loop.stats.steps - steps0, loop.stats.overruns - overruns0
    cpu1 = [_cpu_s(t) for t in tids]
    starts = [t for t in list(loop.stats.starts) if t >= started]
    gaps = [(b - a) * 1e3 for a, b in zip(starts, starts[1:])]
    after = vars(endpoint.counters)
    from tests.server.mavlink_gcs import mavlink2

    ok = []
    for arm in (0, 1):
        ack = gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, arm, timeout_s=5.0)
        ok.append(ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED)
    return {"phase": name, "seconds": elapsed, "periods": steps,
            "due": elapsed / loop.period_wall_s, "gap_p50_ms": _percentile(gaps, 50),
            "gap_p99_ms": _percentile(gaps, 99), "gap_max_ms": max(gaps) if gaps else float("nan"),
            "overruns": overruns, "mavlink_cpu_s": cpu1[0] - cpu0[0],
            "loop_cpu_s": cpu1[1] - cpu0[1],
            **{k: after[k] - before[k] for k in ("bytes_in", "bytes_parsed", "messages_in", "bad_data",
                                                  "dropped_over_budget", "unsigned_writes", "bad_signatures")},
            "arm_disarm_accepted_after": all(ok)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--attackers", type=int, default=2)
    args = parser.parse_args(argv)
    from acrov_server.settings import Settings
    from acrov_server.testing import LiveServer
    from tests.server.mavlink_gcs import Gcs

    settings = Settings(host="127.0.0.1", port=0, viser_port=0, rate_hz=args.rate, data_dir=Path(tempfile.mkdtemp()),
                        record=False, token=TOKEN, mavlink=("udpin:127.0.0.1:0",))
    live = LiveServer(settings).start()
    try:
        assert live.runtime.mavlink is not None
        port = live.runtime.mavlink.endpoints[0].local_address[1]
        gcs = Gcs(f"udpout:127.0.0.1:{port}")
        gcs.heartbeat()
        assert gcs.recv("HEARTBEAT") is not None  # mavutil settles on MAVLink 2 (a new parser) at the first one
        gcs.sign(TOKEN)
        gcs.heartbeat()
        time.sleep(2.0)  # warm-up
        sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # bound, never read: the kernel drops it all
        sink.bind(("127.0.0.1", 0))
        rows = [_phase("quiet", live, gcs, args.seconds, 0, port),
                # The attackers' own CPU load on a 2-core machine, without the endpoint involved:
                _phase("elsewhere", live, gcs, args.seconds, args.attackers, sink.getsockname()[1]),
                _phase("flood", live, gcs, args.seconds, args.attackers, port)]
        sink.close()
        gcs.close()
    finally:
        live.stop()
    period_ms = 1e3 / args.rate
    print(f"MAVLink flood benchmark: {args.rate:g} Hz loop (period {period_ms:g} ms), {args.seconds:g} s per phase, "
          f"{args.attackers} attacker processes; {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    for r in rows:
        print(f"  {r['phase']:9}: periods {r['periods']}/{r['due']:.0f}, gaps p50 {r['gap_p50_ms']:.2f} p99 "
              f"{r['gap_p99_ms']:.2f} max {r['gap_max_ms']:.2f} ms, overruns {r['overruns']}; CPU mavlink thread "
              f"{r['mavlink_cpu_s']:.2f} s, loop thread {r['loop_cpu_s']:.2f} s")
        print(f"             endpoint read {r['bytes_in'] / 1e6:.1f} MB, parsed {r['bytes_parsed'] / 1e3:.0f} kB, "
              f"{r['messages_in']} messages, {r['bad_data']} bad data, {r['dropped_over_budget']} dropped over "
              f"budget, {r['unsigned_writes']} unsigned writes, {r['bad_signatures']} bad signatures; "
              f"signed arm/disarm after: {'ACCEPTED' if r['arm_disarm_accepted_after'] else 'NOT ACCEPTED'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
