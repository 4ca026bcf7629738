"""The safety semantics of the supervisor, period by period (no threads, no wall clock).

Armed state, e-stop latch and re-arm, the stick's neutral rule, e-stop ordering against
commands, the bounded hand-off: each asserted on states and thrusts of the periods that follow.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import pytest

from acrov_server.control.refusals import Busy, Conflict
from acrov_server.control.handoff import Command, CommandQueue, EstopFlag
from acrov_server.control.modes import Active, ModeConflict
from acrov_server.control.pilot_input import Ignored, PilotCommand
from acrov_server.web.runtime import Runtime
from acrov_server.control.supervisor import Supervisor
from acrov_server.control.telemetry_frame import TelemetryFrame

from ..conftest import settings_for


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def sup(tmp_path: Path) -> Supervisor:
    s = Runtime(settings_for(tmp_path, record=False)).supervisor
    s.clock = Clock()
    return s


def fly(s: Supervisor, periods: int) -> list[TelemetryFrame]:
    frames = []
    for _ in range(periods):
        frames.append(s.tick())
        s.clock.t += s.backend.period_s  # type: ignore[attr-defined]
    return frames


def stick(s: Supervisor, **axes: float) -> Ignored | None:
    return s.manual(PilotCommand(**axes, stamp=s.clock()))


def vertical(frame) -> list[float]:
    return frame.thrust_n[4:]


def at_depth(s: Supervisor, depth_m: float = 0.3) -> None:
    s.set_setpoint(depth_m=depth_m, pitch_rad=None)
    fly(s, 200)


def test_the_sim_starts_armed_and_start_disarmed_starts_disarmed(tmp_path: Path) -> None:
    assert Runtime(settings_for(tmp_path, record=False)).supervisor.armed
    disarmed = Runtime(settings_for(tmp_path / "b", record=False, start_disarmed=True)).supervisor
    assert not disarmed.armed
    frame = disarmed.tick()
    assert not frame.armed and frame.mode.armed is False


def test_disarmed_means_zero_thrust_whatever_the_mode(sup: Supervisor) -> None:
    at_depth(sup)
    assert any(abs(x) > 0.05 for x in vertical(fly(sup, 1)[0]))
    out = sup.disarm()
    assert not out.armed and out.active is Active.auto  # the mode stays, the thrust goes
    for frame in fly(sup, 20):
        assert frame.thrust_n == [0.0] * 6 and not frame.armed


def test_disarm_ends_a_plan_in_flight(sup: Supervisor, tmp_path: Path) -> None:
    runtime = Runtime(settings_for(tmp_path / "p", record=False))
    stored = runtime.store.get("scenario")
    assert stored is not None
    plan = stored.prepare()
    sup.start_trajectory(plan)
    fly(sup, 5)
    assert sup.disarm().active is Active.auto
    assert sup.refs.run is None


def test_commands_that_need_thrust_are_refused_while_disarmed(sup: Supervisor, tmp_path: Path) -> None:
    stored = Runtime(settings_for(tmp_path / "p", record=False)).store.get("scenario")
    assert stored is not None
    plan = stored.prepare()
    sup.disarm()
    for command in (sup.surface, lambda: sup.start_trajectory(plan)):
        with pytest.raises(Conflict) as refused:
            command()
        assert refused.value.code == "not_armed"
    assert sup.mode.active is Active.manual and not sup.armed


def test_arming_needs_a_neutral_stick(sup: Supervisor) -> None:
    sup.disarm()
    assert stick(sup, heave=0.6) is Ignored.not_armed
    fly(sup, 3)
    assert fly(sup, 1)[0].thrust_n == [0.0] * 6  # kept as the stick's position, never applied
    with pytest.raises(Conflict) as refused:
        sup.arm()
    assert refused.value.code == "input_not_neutral" and not sup.armed
    stick(sup)
    assert sup.arm().armed


def test_estop_latches_disarms_and_reset_is_refused_meanwhile(sup: Supervisor) -> None:
    at_depth(sup)
    sup.estop()
    assert not sup.armed and sup.mode.active is Active.estop
    assert fly(sup, 1)[0].thrust_n == [0.0] * 6
    controller = sup.controller
    with pytest.raises(ModeConflict) as refused:
        sup.reset(seed=1, controller=controller, plan=None, default_gains=False, recorder_factory=lambda s: None)
    assert refused.value.code == "estop_latched"
    assert sup.mode.active is Active.estop and not sup.armed  # nothing changed
    with pytest.raises(ModeConflict) as arm_refused:
        sup.arm()
    assert arm_refused.value.code == "estop_latched"


def test_input_sent_during_an_estop_never_acts_after_the_rearm(sup: Supervisor) -> None:
    sup.estop()
    assert stick(sup, heave=1.0) is Ignored.estop_latched
    out = sup.set_mode(active=Active.manual, auto_depth=None, auto_pitch=None)  # the re-arm
    assert out.armed and out.active is Active.manual
    for frame in fly(sup, 5):
        assert vertical(frame) == [0.0, 0.0]


def test_after_a_rearm_a_deflected_stick_must_return_to_neutral_before_it_acts(sup: Supervisor) -> None:
    sup.estop()
    sup.set_mode(active=Active.manual, auto_depth=None, auto_pitch=None)
    assert stick(sup, heave=1.0) is Ignored.waiting_for_neutral
    assert vertical(fly(sup, 1)[0]) == [0.0, 0.0]
    assert stick(sup) is None
    assert stick(sup, heave=0.5) is None
    assert vertical(fly(sup, 1)[0]) == pytest.approx([0.55, 0.55])


def test_the_estop_latency_is_measured_to_the_first_period_without_thrust(sup: Supervisor) -> None:
    at_depth(sup)
    received = sup.clock() - 0.03
    sup.estop(received_at=received)
    frame = fly(sup, 1)[0]
    assert frame.thrust_n == [0.0] * 6
    assert sup.estop_latency_s == pytest.approx(0.03)
    assert sup.snapshot().estops == 1


def test_the_frame_carries_armed_lease_and_instance(sup: Supervisor) -> None:
    sup.leases.acquire("console")
    frame = fly(sup, 1)[0]
    assert frame.instance_id == sup.instance_id and frame.armed
    assert frame.lease is not None and frame.lease.client == "console"


# --- the hand-off --------------------------------------------------------------------------
class Target:
    def __init__(self) -> None:
        self.log: list[str] = []


def test_an_estop_overtakes_the_commands_sent_after_it_and_none_sent_before() -> None:
    async def run() -> list[str]:
        clock = Clock()
        queue: CommandQueue[Target] = CommandQueue(8, clock=clock)
        flag = EstopFlag()
        target = Target()
        before = queue.submit(lambda t: t.log.append("before"))
        clock.t += 0.01
        flag.request(clock())  # the e-stop arrives between the two commands
        clock.t += 0.01
        after = queue.submit(lambda t: t.log.append("re-arm"))
        queue.run_pending(target, flag, lambda received: target.log.append("estop"))
        assert not before.done()  # the answers wait for the period's publication
        queue.answer()
        await asyncio.gather(before, after)
        return target.log

    assert asyncio.run(run()) == ["before", "estop", "re-arm"]


def test_a_command_is_answered_after_the_period_that_followed_it_is_published(tmp_path: Path,
                                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """Read your writes: the answer is delivered only once the state it made is published."""
    from acrov_server.control.loop import ControlLoop

    order: list[str] = []
    resolve = Command.resolve

    def resolve_and_note(self: Command[Any], ok: bool, value: object) -> None:  # when the loop hands the answer over
        order.append("answered")
        resolve(self, ok, value)

    async def run() -> None:
        sup = Runtime(settings_for(tmp_path, record=False)).supervisor
        queue: CommandQueue[Supervisor] = CommandQueue(8)

        def publish(frame, snapshot) -> None:  # noqa: ANN001 - the loop's callback
            order.append(f"published auto_depth={snapshot.mode.auto_depth}")

        loop = ControlLoop(sup, time_scale=1.0, commands=queue, estop=EstopFlag(), publish=publish)
        answer = queue.submit(lambda s: s.set_mode(active=Active.auto, auto_depth=True, auto_pitch=None))
        loop._period()
        assert (await answer).auto_depth

    monkeypatch.setattr(Command, "resolve", resolve_and_note)
    asyncio.run(run())
    assert order == ["published auto_depth=True", "answered"]


def test_a_full_hand_off_refuses_at_once_and_a_refusal_reaches_its_caller() -> None:
    async def run() -> None:
        queue: CommandQueue[Target] = CommandQueue(2)
        first = queue.submit(lambda t: 1)
        second = queue.submit(lambda t: (_ for _ in ()).throw(Conflict("no", code="not_armed")))
        with pytest.raises(Busy):
            queue.submit(lambda t: 3)
        assert queue.refused_busy == 1
        queue.run_pending(Target(), EstopFlag(), lambda received: None)
        queue.answer()
        assert await first == 1
        with pytest.raises(Conflict):
            await second

    asyncio.run(run())


def test_a_server_start_marks_the_run_a_killed_server_left_unfinished(tmp_path: Path) -> None:
    from acrov_server.control.recording import read_meta

    first = Runtime(settings_for(tmp_path))
    recorder = first.supervisor.recorder
    assert recorder is not None
    first.supervisor.clock = Clock()
    fly(first.supervisor, 30)
    recorder.flush()
    recorder._events.close()  # killed: the files are closed by the OS, close() never runs
    recorder._csv_file.close()
    second = Runtime(settings_for(tmp_path))
    assert second.interrupted_runs == [recorder.run_id]
    meta = read_meta(recorder.path)
    assert meta["interrupted"] is True and meta["rows"] == 30 and meta["finished"] is None
    assert second.supervisor.recorder is not None and second.supervisor.recorder.run_id != recorder.run_id


def test_an_estop_does_not_wait_for_a_packet_that_does_not_come() -> None:
    """On a paced backend (the hardware link) the loop waits for the next packet; an E-STOP ends that wait
    at the next slice, so a cut link cannot hold it up for the rest of the window."""
    from types import SimpleNamespace

    from acrov_server.control.loop import ControlLoop

    estop = EstopFlag()
    calls: list[float] = []

    def wait_for_sample(timeout_s: float) -> bool:  # a cut link: nothing ever comes
        calls.append(timeout_s)
        if len(calls) == 3:
            estop.request(0.0)  # the pilot presses E-STOP while the loop waits
        return False

    backend = SimpleNamespace(period_s=100.0, paced=True, wait_for_sample=wait_for_sample)
    loop = ControlLoop(SimpleNamespace(backend=backend), time_scale=1.0,  # type: ignore[arg-type]
                       commands=CommandQueue(8), estop=estop, publish=lambda frame, snapshot: None)
    previous = loop.clock() - 60.0  # past the earliest tick (50 s): inside the 125 s window
    asyncio.run(loop._wait_for_packet(previous))
    assert len(calls) == 3 and max(calls) <= 0.005  # returned at the slice after the E-STOP, not at 125 s
    assert estop.pending  # left for the period to take


def test_an_estop_wakes_the_loop_from_its_wait_for_the_next_period() -> None:
    """The stop is applied at once, not at the next deadline: a period of 100 s would hold it 100 s."""
    import threading
    from types import SimpleNamespace

    from acrov_server.control.loop import ControlLoop

    estop = EstopFlag()
    backend = SimpleNamespace(period_s=100.0, paced=False)
    flying = SimpleNamespace(backend=backend, mode=SimpleNamespace(active=SimpleNamespace(value="auto")))
    loop = ControlLoop(flying, time_scale=1.0,  # type: ignore[arg-type]
                       commands=CommandQueue(8), estop=estop, publish=lambda frame, snapshot: None)
    assert loop._estop_wakes()
    woken: list[bool] = []
    waiter = threading.Thread(target=lambda: woken.append(asyncio.run(loop._wait_until(loop.clock() + 100.0))))
    waiter.start()
    ticket = estop.request(0.0)  # before or during the wait: either way it returns at once
    waiter.join(timeout=30.0)  # a hang guard only (the wait would otherwise last 100 s)
    assert not waiter.is_alive() and woken == [True]
    assert ticket == 1 and estop.pending  # left for the period to take
    assert estop.take() == 0.0 and not estop.wait(0.0)  # taken: a wait with nothing pending times out
    # Latched, a request does not wake it: a flood of E-STOPs must not set the loop's pace.
    flying.mode.active.value = "estop"
    assert not loop._estop_wakes()
    estop.request(0.0)
    assert asyncio.run(loop._wait_until(loop.clock() + 0.01, wake=loop._estop_wakes())) is False
    assert estop.pending  # taken by the next period, as before
