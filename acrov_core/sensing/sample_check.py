"""The check every sensor packet passes before a controller sees it, on either backend.

A packet the controller must not act on (lost, non-finite, impossible, frozen) is replaced by
the last good values with ``valid=False``, on which every controller holds its output; the
verdict says what was wrong, for the failsafes (docs/failsafes.md). The depth is judged on its
own: a bad pressure sensor leaves the attitude usable, so auto pitch may go on while auto
depth hands the heave back to the pilot.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from acrov_core.signals import SensorSample

__all__ = ["SampleCheck", "SensorStatus", "SampleReason"]

#: Roll and pitch beyond this are not an attitude this vehicle can have while it answers [rad].
_MAX_TILT_RAD = math.pi / 2
#: A gyro reading beyond this is a fault, not a motion of a 3 kg box in water [rad/s].
_MAX_RATE_RADPS = 20.0


class SampleReason:
    """Why a packet (or its depth) was not used: the codes in :attr:`SensorStatus.reasons`."""

    missing = "missing"  # no packet this period (link cut, or dropped)
    depth_fault = "depth_fault"  # the board's own fault flag
    depth_nonfinite = "depth_nonfinite"
    depth_out_of_range = "depth_out_of_range"
    depth_jump = "depth_jump"  # faster than the vehicle can move
    depth_stuck = "depth_stuck"
    attitude_nonfinite = "attitude_nonfinite"
    attitude_out_of_range = "attitude_out_of_range"


@dataclass(frozen=True, slots=True)
class SensorStatus:
    """The verdict on the latest period's packet, and how long each part has been bad (vehicle time, s)."""

    t_s: float
    received: bool
    depth_ok: bool
    attitude_ok: bool
    leak: bool
    reasons: tuple[str, ...]
    since_good_s: float  # since the last packet that was received with a good attitude
    since_depth_good_s: float  # since the last good depth

    @property
    def ok(self) -> bool:
        return self.received and self.depth_ok and self.attitude_ok


class SampleCheck:
    """Judge each packet; pass good ones through, hold the last good values otherwise.

    Parameters
    ----------
    depth_limits_m : tuple of float
        Depths the sensor can truly read here [m] (above the surface to below the pool's bottom).
    max_depth_rate_mps : float
        A depth change faster than this between two packets is a fault [m/s].
    stuck_s : float or None
        A depth repeated exactly for this long is a frozen sensor [s]; None: no such check (a
        noise-free simulation repeats its depth whenever the vehicle rests).
    """

    def __init__(self, *, depth_limits_m: tuple[float, float], max_depth_rate_mps: float = 1.0,
                 stuck_s: float | None = 2.0) -> None:
        self.depth_limits_m = depth_limits_m
        self.max_depth_rate_mps = max_depth_rate_mps
        self.stuck_s = stuck_s
        self._good: SensorSample | None = None  # the last packet with a good attitude
        self._good_depth: tuple[float, float] | None = None  # (t_s, depth_m) last good
        self._repeat: tuple[float, float] | None = None  # (since t_s, value) of a repeating depth
        self.status = SensorStatus(0.0, True, True, True, False, (), 0.0, 0.0)

    def shift_depth(self, delta_m: float) -> None:
        """The depth's zero moved by ``delta_m`` (readings from now on are that much smaller) [m].

        The last good depth and a repeating one move with it, so that the next reading is neither
        a jump nor the end of a frozen sensor's repeat.
        """
        if self._good_depth is not None:
            self._good_depth = (self._good_depth[0], self._good_depth[1] - delta_m)
        if self._repeat is not None:
            self._repeat = (self._repeat[0], self._repeat[1] - delta_m)
        if self._good is not None:
            self._good = dataclasses.replace(self._good, depth_m=self._good.depth_m - delta_m)

    def admit(self, sample: SensorSample | None, t_s: float) -> SensorSample:
        """The packet the controller gets at ``t_s`` for the one received (None: none arrived)."""
        if sample is None:
            return self._hold(t_s, (SampleReason.missing,), leak=self.status.leak)
        if not sample.valid:  # dropped on the way: it already repeats the last values, as sent
            self._hold(t_s, (SampleReason.missing,), leak=self.status.leak)
            return sample
        depth_reasons = self._depth_reasons(sample)
        attitude_reasons = self._attitude_reasons(sample)
        if attitude_reasons:
            return self._hold(t_s, depth_reasons + attitude_reasons, leak=sample.leak, received=True)
        out = sample
        if depth_reasons:
            held = self._good_depth[1] if self._good_depth is not None else 0.0
            out = dataclasses.replace(sample, depth_m=held, depth_rate_mps=0.0)
        else:
            self._good_depth = (t_s, sample.depth_m)
        self._good = out
        self.status = self._status(t_s, True, depth_reasons, (), sample.leak)
        return out

    def _hold(self, t_s: float, reasons: tuple[str, ...], *, leak: bool, received: bool = False) -> SensorSample:
        depth_bad = [r for r in reasons if r.startswith("depth") or r == SampleReason.missing]
        self.status = self._status(t_s, received, tuple(depth_bad), tuple(reasons), leak)
        if self._good is None:
            return SensorSample(t_s, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, valid=False)
        return dataclasses.replace(self._good, t_s=t_s, valid=False, depth_rate_mps=0.0)

    def _status(self, t_s: float, received: bool, depth_reasons: tuple[str, ...],
                other: tuple[str, ...], leak: bool) -> SensorStatus:
        good_t = t_s if received and not other else (self._good.t_s if self._good is not None else 0.0)
        depth_t = self._good_depth[0] if self._good_depth is not None else 0.0
        reasons = tuple(dict.fromkeys(depth_reasons + other))
        return SensorStatus(t_s=t_s, received=received, depth_ok=not depth_reasons, attitude_ok=not other,
                            leak=leak, reasons=reasons, since_good_s=t_s - good_t,
                            since_depth_good_s=0.0 if not depth_reasons else t_s - depth_t)

    def _depth_reasons(self, s: SensorSample) -> tuple[str, ...]:
        d = s.depth_m
        if s.depth_fault:
            return (SampleReason.depth_fault,)
        if not math.isfinite(d):
            return (SampleReason.depth_nonfinite,)
        lo, hi = self.depth_limits_m
        if not lo <= d <= hi:
            return (SampleReason.depth_out_of_range,)
        if self._good_depth is not None:
            t0, d0 = self._good_depth
            if abs(d - d0) > self.max_depth_rate_mps * max(s.t_s - t0, 0.0) + 0.05:
                return (SampleReason.depth_jump,)
        if self._stuck(s.t_s, d):
            return (SampleReason.depth_stuck,)
        return ()

    def _stuck(self, t_s: float, depth_m: float) -> bool:
        if self.stuck_s is None:
            return False
        if self._repeat is None or self._repeat[1] != depth_m:
            self._repeat = (t_s, depth_m)
            return False
        return t_s - self._repeat[0] >= self.stuck_s

    @staticmethod
    def _attitude_reasons(s: SensorSample) -> tuple[str, ...]:
        angles = (s.roll_rad, s.pitch_rad, s.yaw_rad)
        rates = (s.roll_rate_radps, s.pitch_rate_radps, s.yaw_rate_radps)
        if not all(math.isfinite(v) for v in angles + rates):
            return (SampleReason.attitude_nonfinite,)
        if abs(s.roll_rad) > _MAX_TILT_RAD or abs(s.pitch_rad) > _MAX_TILT_RAD \
                or any(abs(r) > _MAX_RATE_RADPS for r in rates):
            return (SampleReason.attitude_out_of_range,)
        return ()
