"""The values that flow between the vehicle, the trajectory and a controller each period."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SensorSample", "Reference", "Wrench"]


@dataclass(frozen=True, slots=True)
class SensorSample:
    """One sensor packet, what a controller sees (ch. 7.4: every 100 ms).

    Angles are Fossen's zyx Euler angles; the rates are Euler-angle rates derived from the
    gyro (T_Theta applied), and ``depth_rate_mps`` is *estimated* (the AC-ROV does not measure
    it). ``valid`` is False for a dropped packet, whose values repeat the last good ones.
    ``depth_fault`` and ``leak`` are the packet's status flags (the sensor board's own
    diagnosis of its pressure sensor, and its leak detector).
    """

    t_s: float
    depth_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    depth_rate_mps: float
    roll_rate_radps: float
    pitch_rate_radps: float
    yaw_rate_radps: float
    x_m: float = 0.0
    y_m: float = 0.0
    valid: bool = True
    depth_fault: bool = False
    leak: bool = False


@dataclass(frozen=True, slots=True)
class Reference:
    """Depth and pitch references with their first two derivatives (m, rad, s)."""

    depth_m: float
    pitch_rad: float
    depth_rate_mps: float = 0.0
    pitch_rate_radps: float = 0.0
    depth_acc_mps2: float = 0.0
    pitch_acc_radps2: float = 0.0

    @classmethod
    def hold(cls, depth_m: float, pitch_rad: float) -> "Reference":
        """A constant reference (zero rates)."""
        return cls(depth_m=depth_m, pitch_rad=pitch_rad)


@dataclass(frozen=True, slots=True)
class Wrench:
    """Controller output: heave force (positive down) and pitch moment (positive nose-up)."""

    tau_z_n: float
    tau_theta_nm: float
