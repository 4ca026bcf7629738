"""Per-client telemetry queues: bounded, oldest dropped and counted, rate-limited, NaN-safe."""

import asyncio
import json
import math

from acrov_server.telemetry import Subscriber, TelemetryHub, encode_frame


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_a_full_queue_drops_the_oldest_and_counts():
    async def run() -> None:
        sub = Subscriber(rate_hz=1000, maxlen=3)
        for i in range(5):
            sub.offer(f'{{"seq":{i}')
        assert sub.dropped == 2
        messages = [json.loads(sub.message(x)) for x in sub.queue]
        assert [m["seq"] for m in messages] == [2, 3, 4]
        assert all(m["dropped"] == 2 for m in messages)

    asyncio.run(run())


def test_rate_limit_in_wall_clock_time():
    async def run() -> None:
        clock = Clock()
        hub = TelemetryHub(queue_len=1000, clock=clock)
        slow = hub.subscribe(10.0)
        fast = hub.subscribe(100.0)
        for i in range(100):  # one second of a 100 Hz loop
            hub.publish({"seq": i})
            clock.t += 0.01
        assert len(fast.queue) == 100
        assert 10 <= len(slow.queue) <= 11

    asyncio.run(run())


def test_publish_never_blocks_and_a_slow_client_does_not_affect_others():
    async def run() -> None:
        clock = Clock()
        hub = TelemetryHub(queue_len=4, clock=clock)
        stuck = hub.subscribe(1000.0)
        reader = hub.subscribe(1000.0)
        got: list[str] = []

        async def send(text: str) -> None:
            got.append(text)

        stopping = asyncio.Event()
        task = asyncio.create_task(hub.pump(reader, send, stopping))
        for i in range(50):
            hub.publish({"seq": i})
            clock.t += 0.01
            await asyncio.sleep(0)
        await asyncio.sleep(0)
        stopping.set()
        reader.event.set()
        await task
        assert stuck.dropped == 46 and len(stuck.queue) == 4
        assert reader.dropped == 0 and len(got) == 50
        assert json.loads(got[-1]) == {"seq": 49, "dropped": 0}

    asyncio.run(run())


def test_encoding_is_strict_json_even_with_nan():
    text = encode_frame({"a": math.nan, "b": [1.0, math.inf], "c": {"d": -math.inf}}) + "}"
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": {"d": None}}
