"""The emulator's faults: what ``POST /faults`` accepts, the board of active faults, and a faulty line.

Every time here is **vehicle time** (the emulator runs ``--time-scale`` times faster than the
wall clock, and so do its faults): a 3 s link cut at time scale 5 lasts 0.6 s of wall time.
"""

from __future__ import annotations

import enum
import heapq
import itertools
import random
import threading
import time
from dataclasses import dataclass
from typing import Callable, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["FaultKind", "FaultIn", "ActiveFault", "FaultBoard", "FaultyLine", "LINE_FAULTS", "RATE_FAULTS"]


class FaultKind(str, enum.Enum):
    """What can go wrong (docs/hardware-link.md, "The emulator")."""

    loss = "loss"                       # a packet is not delivered (probability ``rate``)
    delay = "delay"                     # delivered ``delay_s`` + U(0, ``jitter_s``) late, in order
    corrupt = "corrupt"                 # one random bit of the packet flipped (probability ``rate``)
    duplicate = "duplicate"             # delivered twice
    reorder = "reorder"                 # held back and delivered after the next packet
    sensor_stuck = "sensor_stuck"       # the measurements freeze at their value when the fault starts
    sensor_nan = "sensor_nan"           # every measurement "no measurement" (NaN on the PC)
    sensor_range = "sensor_range"       # implausible values (depth 150 m, pitch 2.5 rad)
    depth_fault = "depth_fault"         # the pressure sensor's fault bit set
    leak = "leak"                       # the leak bit set
    link_cut = "link_cut"               # the tether is cut: nothing goes up or down
    power_stage_freeze = "power_stage_freeze"  # the power stage hangs: holds its outputs, answers nothing


#: Faults of a line (sensor or thrust direction): they take ``direction``.
LINE_FAULTS = frozenset({FaultKind.loss, FaultKind.delay, FaultKind.corrupt, FaultKind.duplicate, FaultKind.reorder})
#: Faults that hit each packet with a probability ``rate``.
RATE_FAULTS = LINE_FAULTS - {FaultKind.delay} | {FaultKind.sensor_nan, FaultKind.sensor_range}


class FaultIn(BaseModel):
    """``POST /faults``: one fault, from now on, for ``duration_s`` of vehicle time (none: until cleared)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    kind: Literal["loss", "delay", "corrupt", "duplicate", "reorder", "sensor_stuck", "sensor_nan", "sensor_range",
                  "depth_fault", "leak", "link_cut", "power_stage_freeze"]
    rate: float | None = Field(None, ge=0, le=1, allow_inf_nan=False,
                               description="Probability per packet (loss, corrupt, duplicate, reorder, sensor_nan, "
                                           "sensor_range); default 1")
    delay_s: float | None = Field(None, ge=0, le=10, allow_inf_nan=False,
                                  description="Added delay, vehicle time [s] (delay only; default 0.05)")
    jitter_s: float | None = Field(None, ge=0, le=10, allow_inf_nan=False,
                                   description="Uniform extra delay 0..jitter_s [s] (delay only; default 0)")
    duration_s: float | None = Field(None, gt=0, le=1e6, allow_inf_nan=False,
                                     description="How long, vehicle time [s]; absent: until DELETE /faults")
    direction: Literal["sensor", "thrust", "both"] | None = Field(
        None, description="Which line a line fault hits (loss, delay, corrupt, duplicate, reorder); default sensor")

    @model_validator(mode="after")
    def _fields_fit_the_kind(self) -> "FaultIn":
        k = FaultKind(self.kind)
        if self.rate is not None and k not in RATE_FAULTS:
            raise ValueError(f"rate applies to {', '.join(sorted(f.value for f in RATE_FAULTS))}, not {k.value}")
        if (self.delay_s is not None or self.jitter_s is not None) and k is not FaultKind.delay:
            raise ValueError(f"delay_s and jitter_s apply to delay only, not {k.value}")
        if self.direction is not None and k not in LINE_FAULTS:
            raise ValueError(f"direction applies to {', '.join(sorted(f.value for f in LINE_FAULTS))}, "
                             f"not {k.value}")
        return self


@dataclass(frozen=True, slots=True)
class ActiveFault:
    """A fault in force, as ``GET /faults`` lists it."""

    id: int
    kind: FaultKind
    rate: float
    delay_s: float
    jitter_s: float
    direction: str
    since_t_s: float
    until_t_s: float | None

    def hits(self, line: str) -> bool:
        return self.kind not in LINE_FAULTS or self.direction in (line, "both")

    def as_dict(self) -> dict[str, object]:
        return {"id": self.id, "kind": self.kind.value, "rate": self.rate, "delay_s": self.delay_s,
                "jitter_s": self.jitter_s, "direction": self.direction, "since_t_s": self.since_t_s,
                "until_t_s": self.until_t_s}


class FaultBoard:
    """The faults in force (thread-safe); expired ones drop out as vehicle time passes."""

    def __init__(self, clock: Callable[[], float]) -> None:
        self._clock = clock  # vehicle time [s]
        self._lock = threading.Lock()
        self._faults: list[ActiveFault] = []
        self._ids = itertools.count(1)

    def add(self, spec: FaultIn) -> ActiveFault:
        now = self._clock()
        fault = ActiveFault(
            id=next(self._ids), kind=FaultKind(spec.kind), rate=1.0 if spec.rate is None else spec.rate,
            delay_s=0.05 if spec.delay_s is None else spec.delay_s, jitter_s=spec.jitter_s or 0.0,
            direction=spec.direction or "sensor", since_t_s=now,
            until_t_s=None if spec.duration_s is None else now + spec.duration_s)
        with self._lock:
            self._faults.append(fault)
        return fault

    def clear(self) -> int:
        with self._lock:
            n, self._faults = len(self._faults), []
        return n

    def active(self) -> list[ActiveFault]:
        now = self._clock()
        with self._lock:
            self._faults = [f for f in self._faults if f.until_t_s is None or now < f.until_t_s]
            return list(self._faults)

    def find(self, kind: FaultKind, line: str | None = None) -> ActiveFault | None:
        """The first active fault of ``kind`` (hitting ``line``, for a line fault)."""
        for f in self.active():
            if f.kind is kind and (line is None or f.hits(line)):
                return f
        return None


class FaultyLine:
    """One direction of the tether: packets in, packets delivered (or not) through the line faults.

    ``submit`` never blocks: a delayed packet waits in a heap for this line's thread, which
    delivers it in order (a serial line and a point-to-point cable are FIFO: a delay never
    makes a packet overtake another; ``reorder`` does that on purpose).
    """

    def __init__(self, name: str, board: FaultBoard, deliver: Callable[[bytes], None], *, time_scale: float,
                 rng: random.Random, corrupt: Callable[[bytes, random.Random], bytes]) -> None:
        self.name = name
        self.board = board
        self.deliver = deliver
        self.time_scale = time_scale
        self.rng = rng
        self.corrupt_fn = corrupt
        self.counts: dict[str, int] = {k.value: 0 for k in LINE_FAULTS} | {"cut": 0, "delivered": 0}
        self._held: bytes | None = None  # a packet kept back by ``reorder``
        self._heap: list[tuple[float, int, bytes]] = []
        self._order = itertools.count()
        self._last_due = 0.0
        self._cv = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name=f"emulator-line-{name}", daemon=True)
        self._thread.start()

    def _hit(self, kind: FaultKind) -> bool:
        f = self.board.find(kind, self.name)
        return f is not None and (f.rate >= 1.0 or self.rng.random() < f.rate)

    def submit(self, packet: bytes) -> None:
        """Send ``packet`` down the line, through whatever faults are in force now."""
        if self.board.find(FaultKind.link_cut) is not None:
            self.counts["cut"] += 1
            return
        if self._hit(FaultKind.loss):
            self.counts["loss"] += 1
            return
        if self._hit(FaultKind.corrupt):
            self.counts["corrupt"] += 1
            packet = self.corrupt_fn(packet, self.rng)
        copies = [packet]
        if self._hit(FaultKind.duplicate):
            self.counts["duplicate"] += 1
            copies.append(packet)
        if self._held is not None:  # the packet held back goes after this one
            copies.append(self._held)
            self._held = None
        elif self._hit(FaultKind.reorder):
            self.counts["reorder"] += 1
            self._held = packet
            copies.remove(packet)
        delay = self.board.find(FaultKind.delay, self.name)
        extra_s = 0.0 if delay is None else delay.delay_s + self.rng.uniform(0.0, delay.jitter_s)
        if delay is not None:
            self.counts["delay"] += 1
        due = time.monotonic() + extra_s / self.time_scale
        with self._cv:
            for copy in copies:
                self._last_due = max(due, self._last_due)  # FIFO
                heapq.heappush(self._heap, (self._last_due, next(self._order), copy))
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._stop and (not self._heap or self._heap[0][0] > time.monotonic()):
                    timeout = None if not self._heap else max(0.0, self._heap[0][0] - time.monotonic())
                    self._cv.wait(timeout)
                if self._stop:
                    return
                _, _, packet = heapq.heappop(self._heap)
            try:
                self.deliver(packet)
                self.counts["delivered"] += 1
            except Exception:  # noqa: BLE001 - a failed delivery is a lost packet, never a dead line
                pass

    def close(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(timeout=2.0)
