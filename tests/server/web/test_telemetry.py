"""Per-client telemetry queues: bounded, oldest dropped and counted, rate-limited, never stale, NaN-safe."""

import asyncio
import json
import math
from typing import Any

from acrov_server.web.telemetry import Subscriber, TelemetryHub
from acrov_server.control.telemetry_frame import TelemetryFrame, encode_frame

_STATE = {"depth_m": 0.3, "pitch_rad": 0.0, "roll_rad": 0.0, "yaw_rad": 0.0, "x_m": 0.0, "y_m": 0.0,
          "depth_rate_mps": 0.0, "pitch_rate_radps": 0.0, "roll_rate_radps": 0.0, "yaw_rate_radps": 0.0,
          "valid": True}


def frame(seq: int, estimates: dict[str, Any] | None = None) -> TelemetryFrame:
    return TelemetryFrame.model_validate({
        "t": seq * 0.1, "wall": 1e9 + seq * 0.1, "seq": seq, "instance_id": "test",
        "mode": {"auto_depth": False, "auto_pitch": False, "active": "manual", "armed": True}, "armed": True,
        "lease": None, "controller": "pid", "state": _STATE, "truth": None,
        "reference": {"depth_m": 0.3, "pitch_rad": 0.0, "depth_rate_mps": 0.0, "pitch_rate_radps": 0.0,
                      "depth_acc_mps2": 0.0, "pitch_acc_radps2": 0.0, "target_depth_m": None, "target_pitch_rad": None},
        "thrust_n": [0.0] * 6, "saturated": [False] * 6, "commanded": {"tau_z_n": 0.0, "tau_theta_nm": 0.0},
        "applied": {"tau_z_n": 0.0, "tau_theta_nm": 0.0},
        "estimates": estimates or {}, "trajectory": None, "alerts": []})


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_a_full_queue_drops_the_oldest_and_counts():
    async def run() -> None:
        sub = Subscriber(rate_hz=1000, maxlen=3)
        for i in range(5):
            sub.offer(f'{{"seq":{i}', stamp=0.0)
        assert sub.dropped == 2
        messages = [json.loads(sub.message(x)) for _, x in sub.queue]
        assert [m["seq"] for m in messages] == [2, 3, 4]
        assert all(m["dropped"] == 2 for m in messages)

    asyncio.run(run())


def test_rate_limit_in_wall_clock_time():
    async def run() -> None:
        clock = Clock()
        hub = TelemetryHub(queue_len=1000, max_age_s=1.0, clock=clock)
        slow = hub.subscribe(10.0)
        fast = hub.subscribe(100.0)
        for i in range(100):  # one second of a 100 Hz loop
            hub.publish(frame(i))
            clock.t += 0.01
        assert len(fast.queue) == 100
        assert 10 <= len(slow.queue) <= 11

    asyncio.run(run())


def test_publish_never_blocks_and_a_slow_client_does_not_affect_others():
    async def run() -> None:
        clock = Clock()
        hub = TelemetryHub(queue_len=4, max_age_s=1.0, clock=clock)
        stuck = hub.subscribe(1000.0)
        reader = hub.subscribe(1000.0)
        got: list[str] = []

        async def send(text: str) -> None:
            got.append(text)

        stopping = asyncio.Event()
        task = asyncio.create_task(hub.pump(reader, send, stopping))
        for i in range(50):
            hub.publish(frame(i))
            clock.t += 0.01
            await asyncio.sleep(0)
        await asyncio.sleep(0)
        stopping.set()
        reader.event.set()
        await task
        assert stuck.dropped == 46 and len(stuck.queue) == 4
        assert reader.dropped == 0 and len(got) == 50
        last = json.loads(got[-1])
        assert last["seq"] == 49 and last["dropped"] == 0

    asyncio.run(run())


def test_a_client_that_stalled_gets_no_frame_older_than_the_age_limit():
    async def run() -> None:
        clock = Clock()
        hub = TelemetryHub(queue_len=100, max_age_s=1.0, clock=clock)
        sub = hub.subscribe(1000.0)
        for i in range(30):  # 3 s of a 10 Hz loop while the client reads nothing
            clock.t = i * 0.1
            hub.publish(frame(i))
        clock.t = 2.95
        got: list[str] = []

        async def send(text: str) -> None:
            got.append(text)

        stopping = asyncio.Event()
        task = asyncio.create_task(hub.pump(sub, send, stopping))
        await asyncio.sleep(0)
        stopping.set()
        sub.event.set()
        await task
        seqs = [json.loads(m)["seq"] for m in got]
        # Published at 0.0 .. 2.9 s, read at 2.95 s: only the frames of the last second go out.
        assert seqs == list(range(20, 30))
        assert json.loads(got[0])["dropped"] == 20

    asyncio.run(run())


def test_encoding_is_strict_json_even_with_nan():
    text = encode_frame(frame(1, {"a": math.nan, "b": math.inf, "c": -math.inf, "d": 1.0})) + "}"
    assert json.loads(text)["estimates"] == {"a": None, "b": None, "c": None, "d": 1.0}
