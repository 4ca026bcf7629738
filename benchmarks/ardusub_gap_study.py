"""What separates a controller flown through ArduSub from the same controller on the plain simulator.

The ArduSub path differs from ``acrov run`` in three ways that can be switched on one at a time on
the simulator's own plant, in lock step (no network, no threads, the very same floats otherwise):

- ``delay``: the override that answers a sample reaches the vehicle some plant steps (10 ms each)
  after the sample; the old thrusts are held meanwhile (the emulator's physics applies an override
  at its first step after it arrived);
- ``quantise``: each asked thrust goes the backend's way to the thrusters: the T200 curve's inverse,
  ArduSub's mix inverted to RC channels of whole microseconds, the emulated mix, ``calc_thrust_to_pwm``'s
  whole microseconds, back through the curve (:mod:`acrov_core.plant.ardusub_mixer`);
- ``mix``: the same without the rounding to whole microseconds (what the mix cannot make, alone).

Each variant is flown on ``--seeds`` noise seeds (the scenario's own first), beside the plain
simulator (:func:`acrov_server.ardusub_profile.fly_on_simulator`'s ``build_simulation``) and, for
the scenario's seed, the flight through the emulated ArduSub in process, paced at time scale 4 and
in lock step (:func:`acrov_server.ardusub_profile.ardusub_flight`, whose measured delay from an
ATTITUDE to the override's arrival, in the vehicle's time, is printed too).

Run: ``.venv/bin/python benchmarks/ardusub_gap_study.py [--controller nasf] [--seeds 5] [--delays 0,1,2]``
(about 1 s per simulated flight, 15 s for the ArduSub one).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from typing import Any

from acrov_core.closed_loop.simulation import Frame, Plant, control_period
from acrov_core.controllers.registry import make_controller
from acrov_core.experiments.scenarios import load_scenario
from acrov_core.plant import ardusub_mixer as mixer
from acrov_core.plant.thrusters import Allocation
from acrov_core.signals import Wrench
from acrov_server.ardusub_profile import ardusub_flight, depth_metrics, fly_on_simulator, series_of

SCENARIO = "bluerov2-nominal"


def _through_the_mix(alloc: Allocation, units: Any, *, rounded: bool) -> list[float]:
    """The thrusts [N] the emulated ArduSub outputs for ``alloc``'s, by the backend's inverse of its mix."""
    outputs = [mixer.output_for_thrust(u.curve, float(f)) for u, f in zip(units, alloc.thrust_n)]
    if rounded:
        pwm = mixer.pwm_for_channels(mixer.channels_for_outputs(outputs))
        return [u.curve.force(mixer.pwm_to_output(w)) for u, w in zip(units, pwm)]
    # The least-squares inputs, unrounded, through the mix: only what the mix cannot make is lost.
    f = mixer.VECTORED_6DOF_FACTORS
    v, h = [4, 5, 6, 7], [0, 1, 2, 3]
    roll, pitch, thr = (sum(f[i][c] * outputs[i] for i in v) / 4.0 for c in (0, 1, 3))
    yaw, fwd, lat = (sum(f[i][c] * outputs[i] for i in h) / 4.0 for c in (2, 4, 5))
    mixed = mixer.mix_vectored_6dof(mixer.PilotInputs(roll, pitch, yaw, thr, fwd, lat))
    return [u.curve.force(float(o)) for u, o in zip(units, mixed)]


def fly_lockstep(controller: str, *, seed: int, seconds: float = 60.0, delay_steps: int = 0,
                 path: str = "plain", engage: bool = False) -> dict[str, float | None]:
    """The plan on the simulator's plant with the ArduSub path's differences switched on (module docstring).

    ``path``: ``plain`` (the allocation's thrusts), ``mix`` or ``quantise``; ``engage``: the
    controller engaged bumplessly from no thrust on the first sample (``Controller.engage``), where
    the simulator starts it as made.
    """
    sc = load_scenario(SCENARIO)
    config = sc.config()
    plan = sc.build_trajectory().plan_reference().reference
    law = make_controller(controller, sc.gains.get(controller, {}), context=config.controller_context())
    plant = Plant(config, seed=seed, events=sc.events())
    units = config.thrusters.geometry_units
    pair = config.thrusters.vertical_pair()
    period, dt = config.control_period_s, config.plant_dt_s
    held = [0.0] * config.thrusters.count
    frames = []
    if engage:
        law.engage(plant.sample(), out_zero(), plan(0.0))
    for _ in range(int(round(seconds / period))):
        sample, t = plant.sample(), plant.t_s
        ref = plan(t)
        truth = plant.truth()
        thrust_before = list(plant.thrust_n)
        out = control_period(law, sample, ref, manual=None, horizontal=(0.0, 0.0, 0.0),
                             thrusters=config.thrusters, pair=pair)
        asked = out.allocation.thrust_n.tolist() if path == "plain" else \
            _through_the_mix(out.allocation, units, rounded=path == "quantise")
        if delay_steps:
            plant.advance(delay_steps * dt, held)
        plant.advance(period - delay_steps * dt, asked)
        held = asked
        frames.append(Frame(t_s=t, sample=sample, truth=truth, reference=ref, wrench=out.wrench,
                            applied=out.applied, allocation=out.allocation, thrust_n=thrust_before))
    return depth_metrics(series_of(frames, units, config.thrusters.limit_n))


def out_zero() -> Wrench:
    """No thrust (what the backend applies before a controller flies)."""
    return Wrench(0.0, 0.0)


def _fmt(m: dict[str, float | None]) -> str:
    st, rm = m["settling_time_s"], m["ss_rmse_m"]
    return f"{'never' if st is None else f'{st:5.1f}'} s {rm * 1e3 if rm is not None else float('nan'):6.2f} mm"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="nasf")
    parser.add_argument("--seeds", type=int, default=5, help="noise seeds, from the scenario's (default 5)")
    parser.add_argument("--delays", default="0,1,2", help="plant steps of delay to try (10 ms each)")
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--no-ardusub", action="store_true", help="skip the flight through the emulator")
    args = parser.parse_args(argv)
    c = args.controller
    seed0 = load_scenario(SCENARIO).seed
    seeds = list(range(seed0, seed0 + args.seeds))
    print(f"{SCENARIO}, {c}, {args.seconds:g} s: settling of the sensor's depth, steady-state RMSE; seeds {seeds}")
    if not args.no_ardusub:
        for scale in (4.0, None):  # paced as a vehicle is (compressed), and in lock step (the test's)
            flight = ardusub_flight(c, seconds=args.seconds, time_scale=scale)
            d = sorted(flight.answer_delays_s)
            how = "in lock step" if scale is None else f"paced at time scale {scale:g}"
            print(f"through ArduSub, {how} (seed {seed0}): {_fmt(flight.metrics)}; {flight.stale_periods} periods "
                  f"without a sample; each override after its ATTITUDE, vehicle time: median "
                  f"{1e3 * d[len(d) // 2]:.0f} ms, max {1e3 * d[-1]:.0f} ms", flush=True)
    print(f"plain simulator (build_simulation, seed {seed0}): {_fmt(fly_on_simulator(c, seconds=args.seconds))}")
    delays = [int(k) for k in args.delays.split(",")]
    rows = [("plain", k, False) for k in delays] + [(p, k, False) for p in ("mix", "quantise") for k in delays] + \
        [("plain", 0, True), ("quantise", max(delays), True)]
    for path, k, engage in rows:
        runs = [fly_lockstep(c, seed=s, seconds=args.seconds, delay_steps=k, path=path, engage=engage)
                for s in seeds]
        st = [r["settling_time_s"] for r in runs]
        settled = [x for x in st if x is not None]
        rm = [r["ss_rmse_m"] * 1e3 for r in runs if r["ss_rmse_m"] is not None]
        print(f"lockstep {path:<8} delay {10 * k:3d} ms{' engaged' if engage else ''}: " + "  ".join(_fmt(r) for r in runs) +
              f"  | settling median {statistics.median(settled) if settled else float('nan'):.1f} s "
              f"({len(st) - len(settled)} never), RMSE median {statistics.median(rm):.2f} mm", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
