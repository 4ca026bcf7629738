"""``acrov serve`` (the operator server), ``acrov recording metrics`` / ``rerun`` and ``acrov bench-server``."""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path

from typing import TYPE_CHECKING, Any

from acrov_core.cli.arg_types import port, positive_float, seed, whole_number
from acrov_core.errors import UserError
from acrov_core.experiments.data_folders import DATA_DIR_ENV

if TYPE_CHECKING:
    from .settings import Settings

__all__ = ["add_subparsers", "console_urls", "exposure_warnings", "mavlink_lines"]


def console_urls(host: str, port: int, token: str) -> tuple[str, str]:
    shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
    shown = f"[{shown}]" if ":" in shown else shown
    return f"http://{shown}:{port}/?token={token}", f"http://{shown}:{port}/docs"


def _settings(args: argparse.Namespace) -> "Settings":
    """The effective settings of ``acrov serve`` (flags > environment > ``--config`` file > defaults)."""
    from .settings_flags import load_settings

    settings, _, _, _ = load_settings(args)
    return settings


def _check_backend(settings: "Settings") -> None:
    """The hardware backend's flags, on one line each (exit 2); the device and URL are checked when opened."""
    if settings.backend == "hardware":
        missing = [flag for flag, value in (("--serial DEV", settings.serial_device),
                                            ("--thrusters udp://HOST:PORT", settings.thrusters_url)) if not value]
        if missing:
            raise UserError(f"--backend hardware needs {' and '.join(missing)} (the sensor line and the power stage)")
    elif settings.serial_device or settings.thrusters_url:
        raise UserError("--serial and --thrusters are for --backend hardware")
    if settings.vehicle_url and settings.backend != "ardusub":
        raise UserError("--vehicle is for --backend ardusub")


def exposure_warnings(settings: "Settings") -> list[str]:
    """What ``acrov serve`` says about who can reach it (printed at start)."""
    if settings.loopback_only:
        return []
    out = [f"listening on {settings.host}: other machines can reach this server; writes need the token"]
    if settings.public_reads:
        out.append("--public-reads: reads, telemetry and the 3D scene are open to anyone on the network")
        if settings.foxglove_port is not None:
            out.append("--foxglove-port: the live Foxglove topics are open to anyone on the network")
    else:
        out.append("reads and telemetry need the token too, and the 3D scene stays on 127.0.0.1 "
                   "(--public-reads opens them)")
    names = sorted(settings.allowed_hosts)
    out.append(f"Host names accepted besides loop-back: {', '.join(names) if names else 'none'} "
               "(--allowed-host NAME adds one: the name or address clients use to reach this machine)")
    return out


def _vehicle_where(url: str) -> str:
    """Who can reach the vehicle link ``url`` (the same rule as the server's --host and --mavlink)."""
    from .addresses import is_loopback

    kind, _, rest = url.partition(":")
    host = rest.rpartition(":")[0].strip("[]")
    if kind not in ("udpin", "udp", "tcpin") or not host:
        return ""
    if is_loopback(host):
        return "; listening on loop-back only (a vehicle on the network cannot reach it: --vehicle udpin:0.0.0.0:14550)"
    return (f"; WARNING: listening on {host}: other machines can reach it, and the first ArduSub autopilot heard "
            "there is flown")


def mavlink_lines(settings: "Settings", endpoints: list[tuple[str, str]]) -> list[str]:
    """What ``acrov serve`` says about its MAVLink endpoints: (url, local address) each, and who may read."""
    from .addresses import parse_endpoint

    out = []
    for url, local in endpoints:
        parsed = parse_endpoint(url)
        where = f" (bound {local})" if parsed.listening else ""
        reads = ""
        if parsed.listening and not parsed.loopback:
            reads = "; WARNING: other machines can reach it: " + (
                "--public-reads: its streams go to anyone" if settings.public_reads
                else "streams go only to ground stations that sign")
        out.append(f"{url}{where}{reads}")
    return out


def _cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from acrov_server.web.app import create_app
    from .priority import raise_server_priority
    from acrov_server.web.net import bind_socket, uvicorn_config

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    settings = _settings(args)
    _check_backend(settings)
    # The core's look-ups (the user's plants/ and scenarios/) see the same data folder as the server.
    os.environ[DATA_DIR_ENV] = str(settings.data_dir)
    raise_server_priority()  # before any thread starts: they inherit it
    app = create_app(settings)
    server = uvicorn.Server(uvicorn_config(app, settings))

    original_startup = server.startup

    async def startup(sockets: list[Any] | None = None) -> None:  # print the URLs once the port is bound
        await original_startup(sockets=sockets)
        port = settings.port
        for s in getattr(server, "servers", []):
            for sock in s.sockets:
                port = sock.getsockname()[1]
                break
        console, docs = console_urls(settings.host, port, settings.token)
        runtime = app.state.runtime
        print(f"AC-ROV operator server: {runtime.backend.name} backend, scenario {runtime.scenario.name} "
              f"(plant {runtime.scenario.plant}), "
              f"{1 / runtime.backend.period_s:g} Hz, time scale {settings.time_scale:g}", flush=True)
        print(f"  console:  {console}", flush=True)
        print(f"  API docs: {docs}", flush=True)
        if runtime.viser_url:
            print(f"  3D scene: {runtime.viser_url}", flush=True)
        if runtime.foxglove_url:
            print(f"  Foxglove: {runtime.foxglove_url} (open connection, Foxglove WebSocket)", flush=True)
        if settings.token_generated:
            print("  (token generated for this session; set ACROV_TOKEN to choose it)", flush=True)
        if runtime.snapshot.mode.armed is False:
            print("  DISARMED: POST /api/arm (or Arm in the console) before the thrusters can run", flush=True)
        if runtime.mavlink is not None:
            print(f"  MAVLink:  system {settings.mavlink_system_id}, component {settings.mavlink_component_id}; "
                  "commands need signing with SHA-256 of the pilot token (MAVProxy: signing key TOKEN)",
                  flush=True)
            status = runtime.mavlink.status()
            for line in mavlink_lines(settings, [(s["url"], s["local"]) for s in status]):
                print(f"    {line}", flush=True)
        link = getattr(runtime.backend, "link", None)
        if runtime.backend.name == "ardusub" and link is not None:
            where = _vehicle_where(link.url)
            print(f"  vehicle:  {link.url}, ArduSub system {link.target}{where}", flush=True)
        for warning in exposure_warnings(settings):
            print(f"  WARNING: {warning}", flush=True)
        if runtime.interrupted_runs:
            print(f"  marked interrupted: {', '.join(runtime.interrupted_runs)}", flush=True)
        print(f"  data folder: {settings.data_dir}", flush=True)
        if runtime.retention_deleted:
            print(f"  retention: deleted {len(runtime.retention_deleted)} old recordings", flush=True)
        if runtime.supervisor.recorder is not None:
            print(f"  recording: {runtime.supervisor.recorder.path}", flush=True)

    server.startup = startup  # type: ignore[method-assign]
    try:
        sock = bind_socket(settings.host, settings.port, sndbuf_bytes=settings.socket_sndbuf_bytes)
    except OSError as exc:
        raise UserError(f"cannot listen on {settings.host}:{settings.port}: {exc.strerror} (try another --port)") \
            from None
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
    return 0


def _cmd_config_show(args: argparse.Namespace) -> int:
    from .config_file import masked, provenance
    from .settings_flags import load_settings

    settings, flags, path, data = load_settings(args)
    sources = provenance(settings, flags=flags, file=path, file_data=data)
    values = settings.model_dump(mode="json", exclude={"token_generated"})
    values["token"] = masked(settings.token)
    if args.json:
        sys.stdout.write(json.dumps({k: {"value": values[k], "source": sources[k]} for k in sources}) + "\n")
        return 0
    print(f"configuration file: {path if path is not None else 'none (--config FILE or ACROV_CONFIG)'}")
    width = max(len(k) for k in sources)
    for key, source in sources.items():
        print(f"{key:{width}s} = {json.dumps(values[key])}  [{source}]")
    return 0


def _cmd_config_example(args: argparse.Namespace) -> int:
    from .config_file import example_config

    text = example_config()
    if args.path is None:
        sys.stdout.write(text)
        return 0
    path = Path(args.path)
    if path.exists() and not args.force:
        raise UserError(f"{path} exists (--force replaces it)")
    try:
        path.write_text(text)
    except OSError as exc:
        raise UserError(f"cannot write {path}: {exc.strerror}") from None
    print(f"wrote {path}: every setting, commented out at its default (acrov serve --config {path})")
    return 0


def _cmd_metrics(args: argparse.Namespace) -> int:
    from acrov_server.control.recording import recording_metrics

    metrics = recording_metrics(Path(args.path), since_s=args.since, until_s=args.until)
    if args.json:
        sys.stdout.write(json.dumps(metrics, allow_nan=False) + "\n")
        return 0
    try:
        from acrov_core.experiments.metrics_table import format_metrics
        from acrov_core.experiments.metrics import RunMetrics

        print(format_metrics(RunMetrics.model_validate(metrics)))
    except (ImportError, ValueError):
        print(json.dumps(metrics, indent=2))
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from acrov_core.experiments.recording_export import export_with_geometry

    out, counts = export_with_geometry(Path(args.path), None if args.out is None else Path(args.out))
    print(f"wrote {out}: {sum(counts.values())} messages on {len(counts)} topics "
          f"({counts.get('/vehicle/state', 0)} periods)")
    return 0


def _cmd_rerun(args: argparse.Namespace) -> int:
    from acrov_core.identification.rerun import parse_gains, read_stream, rerun

    gains = parse_gains(args.gains)
    result = rerun(read_stream(Path(args.path)), args.controller, gains=gains)
    summary = result.summary()
    if args.json:
        sys.stdout.write(json.dumps(summary, allow_nan=False) + "\n")
        return 0
    print(f"{summary['path']}: {summary['periods']} periods, recorded with {summary['recorded_controller']}, "
          f"re-run with {result.controller} ({summary['gain_changes_replayed']} recorded gain edits replayed)")
    for axis, unit in (("depth", "n"), ("pitch", "nm")):
        d = summary[axis]
        if not d["periods"]:
            print(f"  {axis}: no period driven by a controller")
            continue
        shown = unit.upper() if unit == "n" else "N m"
        print(f"  {axis}: {d['periods']} periods, RMS difference {d[f'rms_diff_{unit}']:.3g} {shown} "
              f"(recorded RMS {d[f'rms_recorded_{unit}']:.3g}), max {d[f'max_diff_{unit}']:.3g} {shown} "
              f"at t = {d['max_diff_t_s']:.1f} s")
    print(f"  driven stretches: {len(summary['segments'])}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    import importlib.util

    root = Path(__file__).resolve().parents[1] / "benchmarks" / "server_bench.py"
    if not root.exists():
        raise UserError(f"{root} is missing (run from a source checkout)")
    spec = importlib.util.spec_from_file_location("acrov_server_bench", root)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return int(module.main(["--clients", str(args.clients), "--rate", str(args.rate), "--seconds", str(args.seconds),
                            *(["--json"] if args.json else [])]))


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from .settings_flags import add_settings_flags

    serve = sub.add_parser("serve", help="run the operator server (REST, WebSocket, console, 3D scene)",
                           allow_abbrev=False,  # --token would be taken for --token-file
                           description="Every flag is a setting (acrov config example lists them with their "
                                       "units); precedence: flags > environment (ACROV_<NAME>) > --config file > "
                                       "defaults.")
    serve.add_argument("--config", default=None, metavar="FILE",
                       help="a TOML file of settings (default: $ACROV_CONFIG; acrov config example writes one)")
    add_settings_flags(serve)
    serve.set_defaults(func=_cmd_serve)

    config = sub.add_parser("config", help="the operator server's settings: the effective ones, an example file")
    config_sub = config.add_subparsers(dest="config_command", required=True)
    show = config_sub.add_parser("show", allow_abbrev=False,
                                 help="the effective settings and where each came from (flag, environment, "
                                      "file, default); the token masked")
    show.add_argument("--config", default=None, metavar="FILE", help="the TOML file (default: $ACROV_CONFIG)")
    show.add_argument("--json", action="store_true", help="one JSON object: {name: {value, source}}")
    add_settings_flags(show)
    show.set_defaults(func=_cmd_config_show)
    example = config_sub.add_parser("example", help="write a commented file with every setting at its default")
    example.add_argument("path", nargs="?", default=None, help="the file to write (default: print it)")
    example.add_argument("--force", action="store_true", help="replace an existing file")
    example.set_defaults(func=_cmd_config_example)

    rec = sub.add_parser("recording", help="recordings of the operator server")
    rec_sub = rec.add_subparsers(dest="recording_command", required=True)
    metrics = rec_sub.add_parser("metrics", help="the Table 8.3 metrics of a recording")
    metrics.add_argument("path", help="a recording folder (runs/recordings/ID), its telemetry.csv or run.mcap, or "
                                      "the timeseries.csv or run.mcap of acrov run")
    metrics.add_argument("--since", type=float, default=None, help="window start, vehicle time [s]")
    metrics.add_argument("--until", type=float, default=None, help="window end, vehicle time [s]")
    metrics.add_argument("--json", action="store_true")
    metrics.set_defaults(func=_cmd_metrics)

    export = rec_sub.add_parser("export", help="write the MCAP (Foxglove, PlotJuggler) of a recording folder")
    export.add_argument("path", help="a recording folder (runs/recordings/ID) or an acrov run --out folder")
    export.add_argument("--out", default=None, metavar="FILE", help="the file to write (default: PATH/run.mcap)")
    export.set_defaults(func=_cmd_export)

    again = rec_sub.add_parser("rerun", help="feed a recording's sensor stream through a controller offline and "
                                             "compare its commands with the recorded ones")
    again.add_argument("path", help="a recording folder (runs/recordings/ID), its telemetry.csv, or an acrov run "
                                    "folder or timeseries.csv")
    again.add_argument("--controller", required=True, help="the controller to fly (one of acrov's controllers)")
    again.add_argument("--gains", default=None, metavar="JSON",
                       help="partial gains as a JSON object: over the recorded gains for the recorded controller, "
                            "over the defaults for another (default: the recorded gains and their edits)")
    again.add_argument("--json", action="store_true", help="print one JSON object")
    again.set_defaults(func=_cmd_rerun)

    bench = sub.add_parser("bench-server", help="loop jitter and command-to-telemetry latency on loopback")
    bench.add_argument("--clients", type=int, default=20, choices=range(1, 101), metavar="N")
    bench.add_argument("--rate", type=positive_float, default=100.0)
    bench.add_argument("--seconds", type=positive_float, default=10.0)
    bench.add_argument("--json", action="store_true")
    bench.set_defaults(func=_cmd_bench)
