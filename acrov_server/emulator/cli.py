"""``acrov emulate``: parsing, the physics it runs, and the process around the emulated vehicle."""

from __future__ import annotations

import argparse
import json
import logging
import signal
from typing import TYPE_CHECKING, Any

from acrov_core.cli.arg_types import PLANT_HELP, port, positive_float, seed
from acrov_core.errors import UserError

if TYPE_CHECKING:
    from acrov_core.plant.environment import EventSchedule
    from acrov_core.closed_loop.simulation import SimConfig

__all__ = ["add_subparsers", "emulator_physics"]


def emulator_physics(scenario: str, rate_hz: float | None, plant: str | None = None
                     ) -> tuple[SimConfig, EventSchedule, int]:
    """The emulated vehicle's physics, events and default seed: the scenario's, on ``plant`` if given.

    The one place where the emulator's plant is chosen, as ``acrov run`` and ``acrov serve``
    choose it: the scenario's plant file (``plant = "pool"``), which ``--plant`` overrides.
    """
    from acrov_core.experiments.scenarios import load_scenario

    from acrov_server.web.runtime import sim_config

    sc = load_scenario(scenario, plant=plant)
    return sim_config(sc, rate_hz), sc.events(), sc.seed


def _cmd_emulate(args: argparse.Namespace) -> int:
    import uvicorn

    from acrov_server.web.net import bind_socket
    from .api import create_control_app
    from .vehicle import EmulatedVehicle

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if args.protocol == "ardusub":
        return _cmd_emulate_ardusub(args)
    if args.vehicle_port:
        raise UserError("--vehicle-port is for --protocol ardusub")
    config, events, default_seed = emulator_physics(args.scenario or "nominal", args.rate, args.plant)
    try:
        control = bind_socket("127.0.0.1", args.control_port or 0, sndbuf_bytes=0)
    except OSError as exc:
        raise UserError(f"--control-port {args.control_port}: cannot listen ({exc.strerror})") from None
    try:
        vehicle = EmulatedVehicle(config, events=events, seed=default_seed if args.seed is None else args.seed,
                                  time_scale=args.time_scale, thrust_port=args.thrust_port or 0,
                                  status=not args.no_status)
    except OSError as exc:
        control.close()
        raise UserError(f"--thrust-port {args.thrust_port}: cannot bind ({exc.strerror})") from None
    control_port = control.getsockname()[1]
    app = create_control_app(vehicle)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="off", timeout_keep_alive=5))
    original_startup = server.startup

    async def startup(sockets: list[Any] | None = None) -> None:  # the line goes out once the API listens
        await original_startup(sockets=sockets)
        info = {"serial": vehicle.serial_device, "thrust_udp": vehicle.thrust_port,
                "control": f"http://127.0.0.1:{control_port}"}
        if args.json:
            print(json.dumps(info), flush=True)
        else:
            print(f"AC-ROV vehicle emulator: scenario {args.scenario or 'nominal'}, sensors every "
                  f"{config.sensors.period_s:g} s, time scale {args.time_scale:g}", flush=True)
            print(f"  serial (sensor packets): {info['serial']}", flush=True)
            print(f"  thrust packets: udp://127.0.0.1:{vehicle.thrust_port}", flush=True)
            print(f"  control API: {info['control']}/docs", flush=True)
            print(f"  serve it: acrov serve --backend hardware --serial {info['serial']} "
                  f"--thrusters udp://127.0.0.1:{vehicle.thrust_port} --time-scale {args.time_scale:g}", flush=True)

    server.startup = startup  # type: ignore[method-assign]
    _run_until_stopped(server, control, vehicle)
    return 0


def _run_until_stopped(server: Any, control: Any, vehicle: Any) -> None:
    # uvicorn re-raises the SIGTERM it caught once it has shut down; a handler of ours (that does
    # nothing) lets the ``finally`` below stop the vehicle and release the pty and ports, then exit 0.
    signal.signal(signal.SIGTERM, lambda *_: None)
    vehicle.start()
    try:
        server.run(sockets=[control])  # until SIGTERM or Ctrl-C (uvicorn's handlers)
    finally:
        vehicle.stop()
        control.close()


def _cmd_emulate_ardusub(args: argparse.Namespace) -> int:
    """A BlueROV2 Heavy under ArduSub on a UDP port (acrov_server/emulator/ardusub_vehicle.py)."""
    import uvicorn

    from acrov_server.web.net import bind_socket
    from .api import create_control_app
    from .ardusub_vehicle import ArdusubVehicle

    if args.thrust_port or args.no_status:
        raise UserError("--thrust-port and --no-status are for --protocol acrov (ArduSub's link is one UDP port: "
                        "--vehicle-port)")
    config, events, default_seed = emulator_physics(args.scenario or "bluerov2-nominal", args.rate, args.plant)
    try:
        control = bind_socket("127.0.0.1", args.control_port or 0, sndbuf_bytes=0)
    except OSError as exc:
        raise UserError(f"--control-port {args.control_port}: cannot listen ({exc.strerror})") from None
    try:
        vehicle = ArdusubVehicle(config, events=events, seed=default_seed if args.seed is None else args.seed,
                                 time_scale=args.time_scale, port=args.vehicle_port or 0)
    except OSError as exc:
        control.close()
        raise UserError(f"--vehicle-port {args.vehicle_port}: cannot bind ({exc.strerror})") from None
    except UserError:
        control.close()
        raise
    control_port = control.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(create_control_app(vehicle), log_level="warning", lifespan="off",
                                           timeout_keep_alive=5))
    original_startup = server.startup

    async def startup(sockets: list[Any] | None = None) -> None:
        await original_startup(sockets=sockets)
        info = {"vehicle": vehicle.url, "control": f"http://127.0.0.1:{control_port}"}
        if args.json:
            print(json.dumps(info), flush=True)
        else:
            print(f"ArduSub (BlueROV2 Heavy) emulator: scenario {args.scenario or 'bluerov2-nominal'}, "
                  f"time scale {args.time_scale:g}", flush=True)
            print(f"  MAVLink: udp 127.0.0.1:{vehicle.port} (answers whoever writes to it)", flush=True)
            print(f"  control API: {info['control']}/docs", flush=True)
            print(f"  serve it: acrov serve --backend ardusub --vehicle {vehicle.url} --plant bluerov2-heavy "
                  f"--scenario {args.scenario or 'bluerov2-nominal'} --time-scale {args.time_scale:g}", flush=True)

    server.startup = startup  # type: ignore[method-assign]
    _run_until_stopped(server, control, vehicle)
    return 0


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    emulate = sub.add_parser("emulate", help="a vehicle emulator speaking the hardware link (pty + UDP), with faults")
    emulate.add_argument("--protocol", choices=("acrov", "ardusub"), default="acrov",
                         help="acrov: the AC-ROV's hardware link (pty + UDP); ardusub: a BlueROV2 Heavy speaking "
                              "ArduSub's MAVLink on one UDP port (docs/ardusub.md)")
    emulate.add_argument("--scenario", default=None, help="physics and events of the emulated vehicle "
                                                          "(default nominal; bluerov2-nominal with --protocol ardusub)")
    emulate.add_argument("--plant", default=None, metavar="NAME|FILE", help=PLANT_HELP)
    emulate.add_argument("--seed", type=seed, default=None, help="sensor-noise and fault seed (default: the "
                                                                 "scenario's)")
    emulate.add_argument("--rate", type=positive_float, default=None, help="sensor packets per vehicle second "
                                                                           "(default: the scenario's, 10)")
    emulate.add_argument("--time-scale", type=positive_float, default=1.0,
                         help="vehicle seconds per wall second (the server's --time-scale must match)")
    emulate.add_argument("--thrust-port", type=port, default=0, help="UDP port of the power stage (default: a free "
                                                                     "one)")
    emulate.add_argument("--control-port", type=port, default=0, help="HTTP port of the control API (default: a "
                                                                      "free one)")
    emulate.add_argument("--vehicle-port", type=port, default=0, help="--protocol ardusub: the vehicle's UDP "
                                                                      "port (default: a free one)")
    emulate.add_argument("--no-status", action="store_true", help="do not answer thrust packets with status packets")
    emulate.add_argument("--json", action="store_true",
                         help='print one line {"serial", "thrust_udp", "control"} ({"vehicle", "control"} with --protocol '
                              'ardusub) and run')
    emulate.set_defaults(func=_cmd_emulate)
