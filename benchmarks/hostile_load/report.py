"""Targets (PASS/FAIL) and the printed report."""

from __future__ import annotations

import contextlib
from collections import Counter
from pathlib import Path
from typing import Any

from .common import HOST, MB, TARGET_ESTOP_E2E_MS, TARGET_GAP_MAX_MS, TARGET_GAP_P99_MS, TARGET_PERIODS_PCT, TARGET_RSS_GROWTH_MB, fmt
from .attackers import DOOR_GROUPS, FOXGLOVE_PROTOCOL, WEB_GROUPS

__all__ = ['report', 'server_log', 'targets']

def _verdict(ok: bool | None) -> str:
    return "n/a" if ok is None else ("PASS" if ok else "FAIL")


def targets(f: dict[str, Any]) -> dict[str, str]:
    def known(*keys: str) -> bool:
        return all(f.get(k) is not None for k in keys)

    return {
        "periods": _verdict(f["periods_pct"] >= TARGET_PERIODS_PCT if known("periods_pct") else None),
        "gap": _verdict(f["gap_beyond_p99_ms"] < TARGET_GAP_P99_MS and f["gap_beyond_max_ms"] < TARGET_GAP_MAX_MS
                        if known("gap_beyond_p99_ms", "gap_beyond_max_ms") else None),
        "estop_loop": _verdict(f["estop_loop_max_ms"] < f["period_wall_ms"]
                               if known("estop_loop_max_ms", "period_wall_ms") else None),
        # An e-stop not seen within 3 s fails the target whatever the others did.
        "estop_e2e": _verdict(None if not f["estops"] else f["estop_seen"] == f["estops"]
                              and f["estop_e2e_max_ms"] < TARGET_ESTOP_E2E_MS),
        "rss": _verdict(f["rss_growth_mb"] < TARGET_RSS_GROWTH_MB if known("rss_growth_mb") else None),
    }


def _counts(counts: dict[str, int] | None) -> str:
    if not counts:
        return "{}"
    return "{" + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1])) + "}"


def _tally_line(name: str, t: dict[str, Any], indent: str = "    ") -> str:
    if "counts" not in t:
        return f"{indent}{name}: {t.get('error', 'no result')}"
    n = sum(v for k, v in t["counts"].items() if k not in ("closed", "kept open"))
    return (f"{indent}{name}: {n} {_counts(t['counts'])}, p50 {fmt(t.get('p50_ms'), '.0f')} ms, "
            f"max {fmt(t.get('max_ms'), '.0f')} ms")


def _attack_lines(attacks: dict[str, Any], processes: int) -> list[str]:
    lines = [f"  attackers ({processes} processes):"]
    bodies = attacks.get("big bodies", {})
    lines.append(f"    big bodies without the token (20-50 MB, {fmt(bodies.get('sent_mb_mean'))} MB sent on "
                 "average before the answer or the close):")
    lines += [_tally_line(k, v, " " * 6) for k, v in bodies.items() if isinstance(v, dict)]
    gets = attacks.get("big GETs", {})
    lines.append(_tally_line(f"big GETs ({fmt(gets.get('points'), '.0f')} points, "
                             f"{fmt(gets.get('mb_per_answer'))} MB each)", gets))
    lines.append(_tally_line("validation flood", attacks.get("validation flood", {})))
    slow = attacks.get("slow connections", {})
    lines.append("    slow connections (a byte every 2 s; times: how long each was let hang on):")
    lines += [_tally_line(k, v, " " * 6) for k, v in slow.items() if isinstance(v, dict)]
    stalled = attacks.get("stalled WebSockets", {})
    lines.append(f"    stalled WebSockets (never read): {_counts(stalled.get('counts', stalled))}")
    reading = dict(attacks.get("reading WebSockets", {}))
    lines.append(f"    reading WebSockets: {reading.pop('connected', 0)} connections, {reading.pop('frames', 0)} "
                 f"frames, max dropped {reading.pop('max_dropped', 0)}, other {_counts(reading)}")
    return lines


def report(f: dict[str, Any]) -> str:
    t = f["targets"]
    lb, la = f["load_before"], f["load_after"]
    up = f["upload"]
    lines = [
        f"hostile load: acrov serve --rate {f['rate_hz']:g}"
        f"{' --foxglove-port 0 --mavlink udpin:' + HOST + ':0' if f.get('doors') else ''} "
        f"(period {fmt(f['period_wall_ms'])} ms), "
        f"{f['window_s']:.1f} s of attack "
        f"on {HOST}; {f['cpus']} CPUs, load {lb[0]:.2f} {lb[1]:.2f} {lb[2]:.2f} before, "
        f"{la[0]:.2f} {la[1]:.2f} {la[2]:.2f} after",
        f"  set-up: {up['points']}-point trajectory ({up['mb']:.1f} MB JSON) uploaded with the token: {up['status']} "
        f"in {up['s']:.2f} s",
        f"  periods run / due:           {fmt(f['periods_run'], '.0f')} / {fmt(f['periods_due'], '.1f')} "
        f"({fmt(f['periods_pct'])} %, +-{fmt(f['periods_uncertainty'])} periods from the health round trips; "
        f"{fmt(f['overruns'], '.0f')} overruns{'; the server RESTARTED' if f['server_restarted'] else ''})   "
        f"{t['periods']} (>= {TARGET_PERIODS_PCT:g} %)",
        f"  tick gap beyond the period:  p99 {fmt(f['gap_beyond_p99_ms'])} ms, max {fmt(f['gap_beyond_max_ms'])} ms "
        f"(gaps p99 {fmt(f['gap_p99_ms'])} ms, max {fmt(f['gap_max_ms'])} ms) [source: {f['gap_source']}]   "
        f"{t['gap']} (p99 < {TARGET_GAP_P99_MS:g} ms, max < {TARGET_GAP_MAX_MS:g} ms)",
        f"    seen by a 50 Hz telemetry reader here: gaps p99 {fmt(f['frames_gap_p99_ms'])} ms, max "
        f"{fmt(f['frames_gap_max_ms'])} ms over {f['frames_gap_samples']} (it dropped {f['reader_max_dropped']}); "
        f"server jitter p50 {fmt(f['jitter_p50_ms'], '.2f')} ms, p99 {fmt(f['jitter_p99_ms'], '.2f')} ms",
        f"  E-STOP inside the loop:      max {fmt(f['estop_loop_max_ms'])} ms, median "
        f"{fmt(f['estop_loop_median_ms'])} ms   {t['estop_loop']} (< 1 period)",
        f"  E-STOP end to end:           max {fmt(f['estop_e2e_max_ms'])} ms, median {fmt(f['estop_e2e_median_ms'])} ms"
        f" ({f['estop_seen']} of {f['estops']} seen, {f['estop_flying_before']} flying with thrust before, "
        f"answers {_counts(f['estop_status'])})   {t['estop_e2e']} (< {TARGET_ESTOP_E2E_MS:g} ms)",
        f"  server RSS:                  {fmt(f['rss_before_mb'])} MB before, {fmt(f['rss_peak_mb'])} MB peak, "
        f"{fmt(f['rss_after_mb'])} MB after (growth {fmt(f['rss_growth_mb'])} MB)   {t['rss']} "
        f"(< {TARGET_RSS_GROWTH_MB:g} MB)",
        f"  server's own view:           status {f['server_status'] or 'n/a'}, refused before the body during the "
        f"window {'n/a' if f['server_refused'] is None else _counts(f['server_refused'])}",
        f"  server's log (stderr):       {fmt(f.get('server_stderr_mb'), '.1f')} MB; warnings and errors by logger "
        f"{_counts(f.get('server_log'))}",
    ]
    doors = f.get("doors")
    processes = len(WEB_GROUPS) + (len(DOOR_GROUPS) if doors else 0)
    return "\n".join(lines + _attack_lines(f["attacks"], processes) + (_door_lines(f["attacks"], doors) if doors else []))


def _door_lines(attacks: dict[str, Any], doors: dict[str, Any]) -> list[str]:
    """What the Foxglove and MAVLink attackers did and were answered (--doors all)."""
    checks = doors.get("checks", {})
    fox, mav = checks.get("foxglove", {}), checks.get("mavlink", {})
    stalled = attacks.get("stalled Foxglove clients", {})
    reading = dict(attacks.get("reading Foxglove clients", {}))
    lines = [f"    Foxglove server (ws://{HOST}:{doors['foxglove_port']}, {FOXGLOVE_PROTOCOL}):",
             f"      stalled clients (raw sockets, 4 kB receive buffer, subscribed to every channel, then never "
             f"read): {_counts(stalled.get('counts', stalled))}",
             f"      reading clients (websockets, subscribed to every channel): {reading.pop('connected', 0)} "
             f"connections, {reading.pop('messages', 0)} messages ({reading.pop('bytes', 0) / MB:.1f} MB); "
             f"/vehicle/state log-time gap max {reading.pop('state_gap_max_ms', 'n/a')} ms, "
             f"{reading.pop('state_lost', 'n/a')} periods missing; other {_counts(reading)}",
             _tally_line("churn (connect, subscribe, first message, close or abort; times: to the first message)",
                         attacks.get("Foxglove churn", {}), " " * 6),
             "      garbage (times: to the answer or the close; MB: the most sent before it):"]
    for name, t in (attacks.get("Foxglove garbage") or {}).items():
        if isinstance(t, dict):
            lines.append(_tally_line(name, t, " " * 8) + f", sent up to {fmt(t.get('sent_mb_max'))} MB")
    junk = attacks.get("Foxglove junk flood", {})
    lines.append(_tally_line(f"junk flood (1 client sending 1-byte text frames that are not JSON, reconnecting; "
                             f"{fmt(junk.get('frames'), '.0f')} frames; times: how long each connection lasted)",
                             junk, " " * 6))
    lines.append(f"      a newcomer halfway through: first /vehicle/state after {fmt(fox.get('first_state_ms'), '.0f')} ms"
                 + (f" ({fox['error']})" if fox.get("error") else ""))
    e = doors.get("mavlink_endpoint", {})
    flood = attacks.get("MAVLink flood", {})
    lines += [f"    MAVLink endpoint (udpin:{HOST}:{doors['mavlink_port']}): flood from 1 process for "
              f"{fmt(flood.get('seconds'))} s (benchmarks/mavlink_flood.py's: 60 kB random datagrams, 100 unsigned "
              "COMMAND_LONGs a datagram, heartbeats signed with a wrong key; 16 source ports)"
              + (f"; {flood['error']}" if "error" in flood else ""),
              f"      the endpoint read {e.get('bytes_in', 0) / MB:.1f} MB, parsed {e.get('bytes_parsed', 0) / MB:.2f} MB"
              f", {e.get('messages_in', 0)} messages, {e.get('bad_data', 0)} bad data, {e.get('dropped_over_budget', 0)}"
              f" over budget, {e.get('dropped_peers', 0)} peers refused, {e.get('unsigned_writes', 0)} unsigned "
              f"commands ignored, {e.get('bad_signatures', 0)} bad signatures; the kernel dropped "
              f"{fmt(doors.get('mavlink_kernel_drops'), '.0f')} datagrams at its socket",
              f"      a newcomer halfway through (unsigned HEARTBEATs every 0.5 s): answered after "
              f"{fmt(mav.get('answered_ms'), '.0f')} ms"]
    return lines


def server_log(path: Path) -> Counter[str]:
    """The server's warnings and errors by logger (``acrov serve`` logs ``time LEVEL logger: message``)."""
    out: Counter[str] = Counter()
    with contextlib.suppress(OSError):
        for line in path.read_text(errors="replace").splitlines():
            parts = line.split(" ", 4)
            if len(parts) >= 4 and parts[2] in ("WARNING", "ERROR", "CRITICAL"):
                out[f"{parts[2]} {parts[3].rstrip(':')}"] += 1
    return out


