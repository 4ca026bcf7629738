"""The 3D scene on a simulated AC-ROV, without the operator server.

Flies a scenario's plan (the thesis profile by default) with a controller, in (scaled) real
time, and feeds the viser scene the same telemetry-frame dicts the server sends. Open the
printed URL in a browser.

    .venv/bin/python examples/01_scene_demo.py [--scenario nominal] [--controller pid]
        [--time-scale 2] [--port 8080] [--duration 180]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from acrov_core.experiments.runner import build_simulation
from acrov_core.closed_loop.simulation import Frame
from acrov_server.scene import start_scene


def telemetry_frame(f: Frame, *, trajectory_id: str, duration_s: float) -> dict[str, Any]:
    """The fields of the server's telemetry frame (issue 5) that the scene reads."""
    tr = f.truth
    return {
        "t": f.t_s,
        "mode": {"active": "trajectory", "auto_depth": True, "auto_pitch": True},
        "truth": {"x_m": tr.eta[0], "y_m": tr.eta[1], "depth_m": tr.depth_m, "roll_rad": tr.eta[3],
                  "pitch_rad": tr.eta[4], "yaw_rad": tr.eta[5]},
        "reference": {"depth_m": f.reference.depth_m, "pitch_rad": f.reference.pitch_rad},
        "thrust_n": [float(x) for x in f.allocation.thrust_n],
        "saturated": [bool(x) for x in f.allocation.saturated],
        "trajectory": {"id": trajectory_id, "elapsed_s": f.t_s, "duration_s": duration_s},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="nominal")
    parser.add_argument("--controller", default="pid")
    parser.add_argument("--time-scale", type=float, default=2.0, help="vehicle seconds per wall second")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=8080)
    parser.add_argument("--duration", type=float, default=None, help="vehicle seconds (default: the plan's)")
    args = parser.parse_args()

    sim, plan = build_simulation(args.scenario, args.controller, record=False)
    duration = args.duration or plan.duration_s
    scene = start_scene(host=args.host, port=args.port, config=sim.config)
    scene.set_trajectory([p.model_dump() for p in plan.points])
    print(f"3D scene: {scene.url}  ({args.scenario}, {args.controller}, x{args.time_scale}; Ctrl-C to stop)")
    start = time.monotonic()
    try:
        while sim.t_s < duration:
            frame = sim.step()
            scene.update(telemetry_frame(frame, trajectory_id=plan.name, duration_s=plan.duration_s))
            # Pace the simulation to the wall clock (scaled), as the server's loop does.
            ahead = sim.t_s / args.time_scale - (time.monotonic() - start)
            if ahead > 0:
                time.sleep(ahead)
        print("plan finished; the scene stays up until Ctrl-C")
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        scene.stop()


if __name__ == "__main__":
    main()
