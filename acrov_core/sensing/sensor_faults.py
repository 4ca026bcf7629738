"""Sensor faults injected between the simulated sensors and the controller (failsafe training).

The kinds are the vehicle emulator's sensor faults (``acrov emulate``), with the same meanings,
so that a pilot can meet each failsafe in simulation first as it would come over the link: a frozen sensor board, a pressure sensor that returns
NaN or an impossible value, the board's own fault flag, the leak detector, and a cut link.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import Enum

from acrov_core.signals import SensorSample

__all__ = ["SensorFaultKind", "SensorFault", "SensorFaults", "RANGE_DEPTH_M", "RANGE_PITCH_RAD"]

#: The implausible values of ``sensor_range`` (here and in the emulator): representable on the
#: wire, impossible in a pool.
RANGE_DEPTH_M = 150.0
RANGE_PITCH_RAD = 2.5


class SensorFaultKind(str, Enum):
    sensor_stuck = "sensor_stuck"  # every value repeats the packet from the fault's start
    sensor_nan = "sensor_nan"  # every measurement is missing (NaN)
    sensor_range = "sensor_range"  # the depth and the pitch read RANGE_DEPTH_M and RANGE_PITCH_RAD
    depth_fault = "depth_fault"  # the board flags its pressure sensor as faulty
    leak = "leak"  # the leak detector is wet
    link_cut = "link_cut"  # no packet arrives at all


@dataclass(frozen=True, slots=True)
class SensorFault:
    """One fault from ``start_t_s`` (vehicle time) for ``duration_s``, or until cleared (None)."""

    kind: SensorFaultKind
    start_t_s: float
    duration_s: float | None = None

    def active(self, t_s: float) -> bool:
        end = math.inf if self.duration_s is None else self.start_t_s + self.duration_s
        return self.start_t_s <= t_s < end


class SensorFaults:
    """The faults scheduled on one vehicle; :meth:`apply` turns a packet into what the faults make of it."""

    def __init__(self) -> None:
        self._faults: list[SensorFault] = []
        self._frozen: dict[SensorFault, SensorSample] = {}

    @property
    def faults(self) -> tuple[SensorFault, ...]:
        return tuple(self._faults)

    def add(self, fault: SensorFault) -> None:
        self._faults.append(fault)

    def clear(self) -> None:
        self._faults.clear()
        self._frozen.clear()

    def active(self, t_s: float) -> frozenset[SensorFaultKind]:
        return frozenset(f.kind for f in self._faults if f.active(t_s))

    def apply(self, sample: SensorSample) -> SensorSample | None:
        """The packet as received under the faults active at ``sample.t_s``; None: none arrives."""
        if not self._faults:
            return sample
        self._forget_finished(sample.t_s)
        out = sample
        for fault in self._faults:
            if not fault.active(sample.t_s):
                continue
            if fault.kind is SensorFaultKind.link_cut:
                return None
            out = self._one(fault, out, sample)
        return out

    def _one(self, fault: SensorFault, out: SensorSample, sample: SensorSample) -> SensorSample:
        kind = fault.kind
        if kind is SensorFaultKind.sensor_stuck:
            frozen = self._frozen.setdefault(fault, sample)
            return dataclasses.replace(frozen, t_s=sample.t_s)
        if kind is SensorFaultKind.sensor_nan:
            nan = math.nan
            return dataclasses.replace(out, depth_m=nan, roll_rad=nan, pitch_rad=nan, yaw_rad=nan, depth_rate_mps=nan,
                                       roll_rate_radps=nan, pitch_rate_radps=nan, yaw_rate_radps=nan)
        if kind is SensorFaultKind.sensor_range:
            return dataclasses.replace(out, depth_m=RANGE_DEPTH_M, pitch_rad=RANGE_PITCH_RAD)
        if kind is SensorFaultKind.depth_fault:
            return dataclasses.replace(out, depth_fault=True)
        return dataclasses.replace(out, leak=True)

    def _forget_finished(self, t_s: float) -> None:
        finished = [f for f in self._faults if f.duration_s is not None and t_s >= f.start_t_s + f.duration_s]
        for fault in finished:
            self._faults.remove(fault)
            self._frozen.pop(fault, None)
