"""Each controller through ArduSub against the same controller on the simulator: the BlueROV2's thesis profile.

Spawns ``acrov emulate --protocol ardusub`` and ``acrov serve --backend ardusub`` (real time), and an
in-process simulator server (time scale 20); for each controller: resets both vehicles to their start
(the simulator's POST /api/sim/reset; the emulator's POST /reset, disarmed; ``--no-reset``: not the
emulated one), switches to it (PUT /api/controller),
arms, flies the scenario's plan (``bluerov2-nominal``) for ``--seconds`` and reads the window's metrics
from each recording, the depth the sensor reported on both sides (the vehicle has no truth). Prints
settling time and steady-state RMSE side by side and whether each is within 20 % (the test flies the
default controller only: ``tests/server/test_ardusub_e2e.py``; every controller in process:
``tests/server/test_ardusub_profile.py``).

Run: ``.venv/bin/python benchmarks/ardusub_profiles.py [--seconds 60] [--controllers pid,nasf] [--json]``
(about ``seconds`` x controllers of wall time); ``--in-process [--time-scale 4]``: the backend and the
emulator in this process, stepped after each ATTITUDE (in lock step, or paced at the time scale),
against the plain simulator (:mod:`acrov_server.ardusub_profile`, what
``tests/server/test_ardusub_profile.py`` flies for every controller).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

from acrov_core.experiments.metrics import compute_metrics
from acrov_server.control.recording import load_timeseries
from acrov_server.settings import Settings
from acrov_server.testing import LiveServer, spawn_ardusub_emulator, spawn_server

TOKEN = "ardusub-profiles-token-0123456789"
CONTROLLERS = ("pid", "nasf", "l1", "l1_ext_pid", "l1_ext_np", "l1_ext_sat")


def _reset_vehicle(api: httpx.Client, control: httpx.Client) -> None:
    """Disarm, put the emulated vehicle back at its start (POST /reset), wait for the server to see it there."""
    api.post("/api/trajectories/stop")
    api.post("/api/disarm").raise_for_status()
    control.post("/reset").raise_for_status()
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        truth = control.get("/truth").json()
        frame = api.get("/api/state").json()
        # Back near the surface (it floats there, then sinks slowly: 0.98 N heavy), and the server sees it there.
        if not truth["autopilot"]["armed"] and truth["depth_m"] < 0.1 and frame["state"]["depth_m"] < 0.15:
            return
        time.sleep(0.2)
    raise RuntimeError("the emulated vehicle did not come back to its start")


def _fly(api: httpx.Client, controller: str, seconds: float) -> tuple[float, str]:
    """Switch, arm, fly the scenario's plan for ``seconds``; (the plan's start t, the run id)."""
    api.post("/api/trajectories/stop")  # a plan of the previous controller, if any
    # The gains check of a switch runs in a worker (seconds on a loaded machine): the clients wait up to 180 s.
    api.put("/api/controller", json={"name": controller}).raise_for_status()
    api.post("/api/manual", json={}).raise_for_status()
    deadline = time.monotonic() + 60.0
    while not api.get("/api/state").json()["armed"]:
        r = api.post("/api/arm")
        if r.status_code == 200:
            break
        # After a reset the pre-dive checks want a stretch of good samples first (the depth jumped).
        if r.status_code != 409 or time.monotonic() > deadline:
            raise RuntimeError(f"{controller}: arming refused: {r.text}")
        time.sleep(0.5)
    api.post("/api/trajectories/scenario/start").raise_for_status()
    deadline = time.monotonic() + 3 * seconds + 30
    while time.monotonic() < deadline:
        frame = api.get("/api/state").json()
        run = frame["trajectory"]
        if run is not None and run["started_t_s"] is not None and frame["t"] >= run["started_t_s"] + seconds:
            return float(run["started_t_s"]), api.get("/api/health").json()["run_id"]
        time.sleep(0.1)
    raise RuntimeError(f"{controller}: the plan did not run {seconds} s")


def _metrics(folder: Path, since_s: float, until_s: float) -> dict[str, Any]:
    rows = int(round((until_s - since_s) / 0.1))
    deadline = time.monotonic() + 15.0
    while True:
        try:
            ts = load_timeseries(folder, since_s=since_s, until_s=until_s)
            if len(ts) >= rows:
                break
        except Exception:  # noqa: BLE001 - not flushed yet
            pass
        if time.monotonic() > deadline:
            raise RuntimeError(f"{folder}: the rows of [{since_s}, {until_s}) were not flushed")
        time.sleep(0.2)
    ts = dataclasses.replace(ts, depth_m=ts.depth_meas_m, pitch_rad=ts.pitch_meas_rad)
    depth = compute_metrics(ts).model_dump(mode="json")["depth"]
    return {"settling_time_s": depth["settling_time_s"], "ss_rmse_m": depth["ss_rmse_m"]}


def measure(seconds: float, controllers: list[str], *, reset: bool = True) -> list[dict[str, Any]]:
    logging.getLogger("acrov.server").setLevel(logging.ERROR)
    out: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="acrov-ardusub-profiles-") as tmp:
        folder = Path(tmp)
        emulator = spawn_ardusub_emulator(folder)
        try:
            server = spawn_server(folder, "--backend", "ardusub", "--vehicle", emulator.vehicle, "--plant",
                                  "bluerov2-heavy", "--scenario", "bluerov2-nominal", token=TOKEN)
            settings = Settings(host="127.0.0.1", port=0, viser_port=0, time_scale=20.0, data_dir=folder / "sim",
                                token=TOKEN, frontend_dir=folder / "no-frontend", scenario="bluerov2-nominal")
            try:
                with LiveServer(settings) as sim_server, \
                        httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {TOKEN}"},
                                     timeout=180.0) as sub, \
                        httpx.Client(base_url=sim_server.url, headers={"Authorization": f"Bearer {TOKEN}"},
                                     timeout=180.0) as sim, \
                        httpx.Client(base_url=emulator.control, timeout=30.0) as control:
                    for name in controllers:
                        sim.post("/api/sim/reset", json={}).raise_for_status()
                        s0, srun = _fly(sim, name, seconds)
                        got_sim = _metrics(folder / "sim" / "recordings" / srun, s0, s0 + seconds)
                        if reset:
                            _reset_vehicle(sub, control)
                        a0, arun = _fly(sub, name, seconds)
                        got_sub = _metrics(folder / "runs" / "recordings" / arun, a0, a0 + seconds)
                        out.append({"controller": name, "ardusub": got_sub, "simulator": got_sim})
            finally:
                server.stop()
        finally:
            emulator.stop()
    return out


def measure_in_process(seconds: float, controllers: list[str], time_scale: float | None) -> list[dict[str, Any]]:
    """Every controller through the backend in process (:mod:`acrov_server.ardusub_profile`) and on the simulator."""
    from acrov_server.ardusub_profile import fly_on_simulator, fly_through_ardusub

    out = []
    for name in controllers:
        sub, stale = fly_through_ardusub(name, seconds=seconds, time_scale=time_scale)
        out.append({"controller": name, "ardusub": sub, "simulator": fly_on_simulator(name, seconds=seconds),
                    "stale_periods": stale})
    return out


def _within(a: float | None, b: float | None) -> str:
    if a is None or b is None:
        return "-"
    return "yes" if abs(a - b) <= 0.2 * abs(b) else "NO"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--controllers", default=",".join(CONTROLLERS))
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--no-reset", action="store_true",
                        help="fly each controller from where the last one left the vehicle (the old way)")
    parser.add_argument("--in-process", action="store_true",
                        help="the backend and the emulator in this process, stepped after each ATTITUDE, at "
                             "--time-scale, against the plain simulator (build_simulation): no paced loop")
    parser.add_argument("--time-scale", type=float, default=None,
                        help="with --in-process: the emulator's physics paced at this scale (default: in lock "
                             "step with the backend's answers, as the test flies it)")
    args = parser.parse_args(argv)
    names = [c for c in args.controllers.split(",") if c]
    if args.in_process:
        rows = measure_in_process(args.seconds, names, args.time_scale)
    else:
        rows = measure(args.seconds, names, reset=not args.no_reset)
    if args.json:
        print(json.dumps(rows))
        return 0
    if not args.in_process:
        how = "served, real time"
    else:
        how = "in process, " + ("in lock step" if args.time_scale is None else f"at time scale {args.time_scale:g}")
    print(f"bluerov2-nominal, {args.seconds:g} s of the plan, the sensor's depth; ArduSub ({how}) / simulator")
    print(f"{'controller':<12} {'settling [s]':>22} {'within 20 %':>11} {'ss RMSE [mm]':>22} {'within 20 %':>11}")
    for r in rows:
        a, s = r["ardusub"], r["simulator"]
        st = f"{a['settling_time_s'] or float('nan'):.1f} / {s['settling_time_s'] or float('nan'):.1f}"
        rm = f"{a['ss_rmse_m'] * 1e3:.2f} / {s['ss_rmse_m'] * 1e3:.2f}"
        print(f"{r['controller']:<12} {st:>22} {_within(a['settling_time_s'], s['settling_time_s']):>11} "
              f"{rm:>22} {_within(a['ss_rmse_m'], s['ss_rmse_m']):>11}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
