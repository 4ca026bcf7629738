"""The hand-off between ArduSub's own modes and our autopilot, and the failsafes that hold or surface.

An emulated ArduSub and the backend in-process (loopback UDP), in lock step (the emulator waits
for the answer to each ATTITUDE; paced at time scale 20 while the link is cut), the backend
stepped after each ATTITUDE, as the control loop paces it. The thrust at the switch is read
back from SERVO_OUTPUT_RAW, as the backend reports it; its bound is a part of the force the
hold needs (W - B), not a time.
"""

from __future__ import annotations

from typing import Iterator

import numpy as np
import pytest

from acrov_core.controllers.registry import make_controller
from acrov_core.experiments.scenarios import load_scenario
from acrov_core.plant.environment import BuoyancyChange, EventSchedule
from acrov_core.plant.thrusters import allocation_matrix
from acrov_core.signals import Reference, Wrench
from acrov_server.backends.ardusub import ArdusubBackend
from acrov_server.emulator.ardusub_control import HOVER_THROTTLE
from acrov_server.emulator.ardusub_vehicle import ALT_HOLD, MANUAL, STABILIZE, SURFACE, ArdusubVehicle
from acrov_server.emulator.faults import FaultIn
from acrov_server.web.runtime import sim_config

from ..waiting import until

HOLD_M = 0.5
PAYLOAD_N = 1.0
STICKS = (0.0, 0.0, 0.0, 0.0, 0.0)
SCALE = 20.0


class Rig:
    def __init__(self) -> None:
        self.config = sim_config(load_scenario("bluerov2-nominal"), None)
        # 1 N of payload (W - B about 2 N, within the PID's 2.2 N integral limit): the hold needs each vertical
        # T200 outside its dead band (0.5 N against 0.39 N), where the thrust of a PWM is continuous.
        events = EventSchedule(buoyancy=[BuoyancyChange(t_s=0.0, delta_n=-PAYLOAD_N)])
        # In lock step with the backend's answers (no missed sample, as fast as both compute); the GCS
        # HEARTBEAT at 1 Hz of time scale 20, well inside FS_GCS_TIMEOUT however fast that runs.
        self.vehicle = ArdusubVehicle(self.config, events=events, seed=5, time_scale=SCALE, lockstep=True).start()
        self.controller = make_controller("pid", context=self.config.controller_context())
        self.backend = ArdusubBackend.open(self.config, self.controller, url=self.vehicle.url, wait_s=10.0,
                                           time_scale=SCALE)
        self.heave_row = allocation_matrix(self.config.thrusters)[2]
        self.net_weight_n = self.config.vehicle.floatability_n + PAYLOAD_N

    def step(self, *, reference: Reference | None = None, vehicle: str | None = None,
             manual: Wrench = Wrench(0.0, 0.0)) -> float:
        """One period (ours holding ``reference``, the pilot's ``manual``, or the vehicle's mode); the heave [N] out."""
        b = self.backend
        b.wait_for_sample(0.5)
        b.set_output(armed=True, estop=False)
        b.set_vehicle_mode(vehicle, sticks=STICKS)
        b.step(reference=reference, manual=None if reference is not None else manual, horizontal=(0.0, 0.0, 0.0))
        return b._commanded_wrench()[0]

    def close(self) -> None:
        self.backend.close()
        self.vehicle.stop()


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    r = Rig()
    yield r
    r.close()


def _hold_ours(rig: Rig) -> list[float]:
    """Arm, dive to about HOLD_M by hand, our PID holding there (engaged as a mode change does); the heave of 25 periods."""
    b = rig.backend
    until(lambda: (rig.step(), b.vehicle_armed())[1] is True, "armed")

    def depth() -> float:
        f = b.last_frame
        return -1.0 if f is None else f.sample.depth_m

    if depth() < HOLD_M:
        # Down at a few cm/s (2 N more than W - B against the heave damping), then 5 s of the thrust that
        # balances W - B: our PID engages on a vehicle at rest, from the thrust that holds it.
        until(lambda: (rig.step(manual=Wrench(2.0 - rig.net_weight_n, 0.0)), depth())[1] >= HOLD_M, "dived",
              guard_s=120.0)
        for _ in range(50):
            rig.step(manual=Wrench(-rig.net_weight_n, 0.0))
    ref = Reference.hold(depth(), 0.0)
    b.set_controller(rig.controller, reference=ref)
    for _ in range(int(20.0 / rig.config.control_period_s)):  # 20 s of vehicle time
        rig.step(reference=ref)
    last = b.last_frame
    assert last is not None
    assert abs(last.sample.depth_rate_mps) < 0.02, last.sample  # holding, not still diving
    return [rig.step(reference=ref) for _ in range(25)]


def test_the_hand_off_to_alt_hold_and_back_is_bumpless(rig: Rig) -> None:
    """The vertical thrust at each switch stays within a quarter of W - B, the force the hold needs.

    Without the way through STABILIZE the step would be all of W - B: MANUAL never sets the
    attitude controller's throttle, so ALT_HOLD's integrator would start from no vertical thrust.
    """
    b, v = rig.backend, rig.vehicle
    before = _hold_ours(rig)
    hold_n = float(np.mean(before))
    bound_n = 0.25 * rig.net_weight_n
    assert hold_n == pytest.approx(-rig.net_weight_n, abs=bound_n)  # ours holds with -(W - B): upward
    assert v.state.throttle_in == HOVER_THROTTLE and v.state.mode == MANUAL
    changes = len(v.state.mode_changes)
    after = [rig.step(vehicle="alt_hold") for _ in range(40)]
    assert [m for _, m, _ in v.state.mode_changes[changes:]] == [STABILIZE, ALT_HOLD]
    assert b.vehicle_mode() == ALT_HOLD and v.state.throttle_in != HOVER_THROTTLE
    step_n = max(abs(f - hold_n) for f in after)
    print(f"W - B {rig.net_weight_n:.2f} N; ours {min(before):.2f}..{max(before):.2f} N; into ALT_HOLD "
          f"{min(after):.2f}..{max(after):.2f} N (largest step {step_n:.2f} N)")
    assert step_n <= bound_n
    # Back to ours: the controller engaged (as the supervisor's mode change does) from the thrust ArduSub outputs.
    frame = b.last_frame
    assert frame is not None and frame.applied.tau_z_n == pytest.approx(after[-1])
    ref = Reference.hold(frame.sample.depth_m, 0.0)
    b.set_controller(rig.controller, reference=ref)
    back = [rig.step(reference=ref) for _ in range(40)]
    assert b.vehicle_mode() == MANUAL
    step_back_n = max(abs(f - after[-1]) for f in back)
    print(f"back to ours {min(back):.2f}..{max(back):.2f} N (largest step {step_back_n:.2f} N)")
    assert step_back_n <= bound_n


def _holding(rig: Rig) -> Reference:
    """Armed, ours holding where the vehicle is (after the hand-off test: already there)."""
    b = rig.backend
    until(lambda: (rig.step(), b.vehicle_armed())[1] is True, "armed")
    # Ours in MANUAL, as the vehicle's HEARTBEAT shows it (a hand-back of the test before may still be on its way).
    until(lambda: (rig.step(), b.vehicle_mode())[1] == MANUAL, "MANUAL shown")
    frame = b.last_frame
    assert frame is not None
    ref = Reference.hold(frame.sample.depth_m, 0.0)
    b.set_controller(rig.controller, reference=ref)
    return ref


def _reported_change(rig: Rig, ref: Reference) -> tuple[str, str]:
    """Ours flying until the backend reports the vehicle's own mode change (once: the next call has none)."""
    taken: list[tuple[str, str]] = []

    def reported() -> bool:
        rig.step(reference=ref)
        change = rig.backend.take_vehicle_mode_change()
        if change is not None:
            taken.append(change)
        return bool(taken)

    until(reported, "the vehicle's own mode change reported")
    assert rig.backend.take_vehicle_mode_change() is None
    return taken[0]


def test_the_gcs_failsafe_hold_action_holds_depth_armed(rig: Rig) -> None:
    """FS_GCS_ENABLE 3: no GCS heartbeat for FS_GCS_TIMEOUT and the vehicle holds depth in ALT_HOLD, armed."""
    b, v = rig.backend, rig.vehicle
    saved = {k: v.params[k] for k in ("FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "FS_PILOT_INPUT")}
    v.params.update(FS_GCS_ENABLE=3, FS_GCS_TIMEOUT=2.0, FS_PILOT_INPUT=0)
    try:
        ref = _holding(rig)
        v.lockstep = False  # no answer can come through the cut: the vehicle's clock runs on its own
        v.faults.add(FaultIn(kind="link_cut", duration_s=4.0))
        changes = len(v.state.mode_changes)
        # Its action, which outlasts the failsafe (a step may wait out the whole cut: 10 s of vehicle time).
        until(lambda: (rig.step(reference=ref), [w for _, _, w in v.state.mode_changes[changes:]])[1]
              == ["gcs failsafe"], "the GCS failsafe's ALT_HOLD")
        assert v.state.armed and v.state.mode == ALT_HOLD
        taken = _reported_change(rig, ref)
        assert taken[0] == "alt_hold", taken
        frame = b.last_frame
        assert frame is not None and abs(v.plant.truth().depth_m - frame.reference.depth_m) < 0.1
    finally:
        v.faults.clear()
        v.params.update(saved)
        v.lockstep = True


def test_the_leak_failsafe_surface_action_ascends(rig: Rig) -> None:
    """FS_LEAK_ENABLE 2: a leak puts the armed vehicle in SURFACE, which climbs."""
    b, v = rig.backend, rig.vehicle
    v.params.update(FS_LEAK_ENABLE=2, FS_GCS_ENABLE=0)  # the leak's action alone (the GCS row: the test above)
    try:
        ref = _holding(rig)
        start = v.plant.truth().depth_m
        v.faults.add(FaultIn(kind="leak"))
        until(lambda: (rig.step(reference=ref), v.state.mode)[1] == SURFACE, "SURFACE")
        assert v.state.mode_changes[-1][2] == "leak failsafe"
        # The backend reports the vehicle's own change once (the supervisor follows it: the next periods fly
        # "vehicle" SURFACE), and does not fight it.
        taken = _reported_change(rig, ref)
        assert taken[0] == "surface", taken
        until(lambda: (rig.step(vehicle="surface"), v.plant.truth().depth_m)[1] < start - 0.1,
              lambda: f"climbing from {start:.2f} m: {v.plant.truth().depth_m:.2f} m, mode {v.state.mode}, "
                      f"{v.state.pwm_us}, {v.depth.target_up_cm:.1f} cm, {v.state.mode_changes[-3:]}, {v.state.disarms[-2:]}")
        assert v.state.mode in (SURFACE, ALT_HOLD) and v.state.armed, v.state.disarms[-2:]
    finally:
        v.faults.clear()
        v.params.update(FS_LEAK_ENABLE=1, FS_GCS_ENABLE=2)
