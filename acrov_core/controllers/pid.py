"""PID depth and pitch autopilot (thesis eq. 4.1-4.5, gains of ch. 4.2.2).

u = Kp e + Ki int(e) + Kd e_dot per axis with e = reference - measurement, which is what the
thesis ran; eq. 4.5's sign typo on the depth derivative is read as the standard form. Our
additions, in the manner of ArduPilot's AC_PID:

- NaN guards: a dropped or non-finite sample holds the last output and freezes the state.
- The derivative uses the estimated depth rate and the gyro's pitch rate (no raw
  differentiation of 10 Hz samples) and goes through a first-order filter. The thesis
  differentiated the measured depth: ``depth_derivative = "difference"`` does that (the
  backward difference of the depth samples over their time step, then the same filter).
- The integrator stores its *term* [N or N m] so gain edits never jump the output, is
  bounded, and, with anti-windup on, may only shrink while the axis saturates (turn it off
  to show the thesis' plain PID).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from ..signals import Reference, SensorSample, Wrench
from .base import AuthorityTerm, Axis, Controller, DepthLaw, Linearisation

__all__ = ["PIDGains", "PIDController", "PIDAxis", "PIDLoop", "PIDLinearisation", "integral_authority"]

Gain = Annotated[float, Field(ge=0, le=1e4, allow_inf_nan=False)]


class PIDGains(BaseModel):
    """PID gains per axis; depth from the ISTSE rule, pitch from Ziegler-Nichols (ch. 4.2.2)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    depth_kp: Gain = Field(4.89, description="Depth proportional gain [N/m]")
    depth_ki: Gain = Field(0.46, description="Depth integral gain [N/(m s)]")
    depth_kd: Gain = Field(13.92, description="Depth derivative gain [N s/m]")
    pitch_kp: Gain = Field(0.1, description="Pitch proportional gain [N m/rad]")
    pitch_ki: Gain = Field(0.3, description="Pitch integral gain [N m/(rad s)]")
    pitch_kd: Gain = Field(0.05, description="Pitch derivative gain [N m s/rad]")
    derivative_filter_s: float = Field(0.1, ge=0, le=5, allow_inf_nan=False,
                                       description="Time constant of the derivative's low-pass filter [s] (0: none)")
    depth_integral_limit_n: float = Field(2.2, gt=0, le=50, allow_inf_nan=False,
                                          description="Bound on the depth integral term [N]")
    pitch_integral_limit_nm: float = Field(0.2, gt=0, le=10, allow_inf_nan=False,
                                           description="Bound on the pitch integral term [N m]")
    anti_windup: bool = Field(True, description="Integrator may only shrink while the axis saturates")
    depth_derivative: Literal["observer", "difference"] = Field(
        "observer", description="Depth rate of the derivative: the depth-rate observer's ('observer'), or the "
                                "backward difference of the measured depth ('difference', the thesis')")


class PIDAxis:
    """One PID channel with its integral term and filtered derivative term (plain floats).

    Shared by the PID autopilot and the extended L1's PID augmentation (eq. 6.2).
    """

    __slots__ = ("integral", "derivative", "output")

    def __init__(self) -> None:
        self.integral = 0.0
        self.derivative = 0.0
        self.output = 0.0

    def update(self, error: float, error_rate: float, *, kp: float, ki: float, kd: float, dt: float,
               filter_s: float, integral_limit: float, saturated: bool = False, anti_windup: bool = False,
               integrate: bool = True) -> float:
        """One period; ``integrate=False`` freezes the integrator (conditional integration).

        With ``anti_windup`` the integrator may only shrink while ``saturated`` (AC_PID).
        """
        if not (math.isfinite(error) and math.isfinite(error_rate)):
            return self.output
        alpha = 1.0 if filter_s <= 0.0 else dt / (filter_s + dt)
        self.derivative += alpha * (kd * error_rate - self.derivative)
        increment = ki * error * dt
        grows = increment * self.integral > 0.0 or self.integral == 0.0
        if integrate and not (anti_windup and saturated and grows):
            self.integral = max(-integral_limit, min(integral_limit, self.integral + increment))
        self.output = kp * error + self.integral + self.derivative
        return self.output

    def engage(self, output: float, error: float, error_rate: float, *, kp: float, kd: float,
               integral_limit: float) -> None:
        """Choose the integral term so that the output equals ``output`` now (bumpless)."""
        self.derivative = kd * error_rate
        self.integral = max(-integral_limit, min(integral_limit, output - kp * error - self.derivative))
        self.output = kp * error + self.integral + self.derivative

    def prime(self, output: float, error: float, error_rate: float, *, kp: float, ki: float, kd: float, dt: float,
              integral_limit: float) -> None:
        """Choose the state so that the *next* :meth:`update` with these errors returns ``output``."""
        self.engage(output - ki * error * dt, error, error_rate, kp=kp, kd=kd, integral_limit=integral_limit)
        self.output = output


@dataclass(frozen=True)
class PIDLoop:
    """One axis' law as the margin check sees it: u = kp e + ki int(e) + kd e_dot, derivative filtered.

    Parameters
    ----------
    kp, ki, kd : float
        Proportional [N/m or N m/rad], integral [N/(m s) or N m/(rad s)] and derivative
        [N s/m or N m s/rad] gains.
    derivative_filter_s : float
        Time constant of the first-order derivative filter [s] (0: none).
    names : tuple of str
        The gain fields behind kp, ki and kd, for the messages.
    """

    kp: float
    ki: float
    kd: float
    derivative_filter_s: float
    names: tuple[str, str, str]


@dataclass(frozen=True)
class PIDLinearisation(Linearisation):
    """A depth and a pitch PID loop at the control period: checked by their discrete margins."""

    depth: PIDLoop
    pitch: PIDLoop

    def loop(self, axis: Axis) -> PIDLoop:
        """The loop on ``axis``."""
        return self.depth if axis == "depth" else self.pitch


def integral_authority(label: str, ki: float, error_m: float, horizon_s: float, limit: float, ki_name: str,
                       limit_name: str) -> AuthorityTerm:
    """An integrator's build-up ``ki e T`` [N] within the horizon T, capped at its bound ``limit`` [N]."""
    built = ki * error_m * horizon_s
    if built >= limit:
        return AuthorityTerm(f"{label} at its {limit:g} N bound", limit, (limit_name,))
    return AuthorityTerm(f"{label} over {horizon_s:g} s", built, (ki_name,))


class PIDController(Controller[PIDGains]):
    """The thesis' PID on depth and pitch, with AC_PID-style guards (see module docstring)."""

    name = "pid"
    Gains = PIDGains
    description = "PID (eq. 4.1-4.5): ISTSE-tuned depth, Ziegler-Nichols pitch"
    colour = "tab:orange"

    @classmethod
    def linearisation(cls, gains: PIDGains) -> PIDLinearisation:
        """Both axes' PID with the shared derivative filter (the integral bounds and anti-windup are
        inactive in the small-signal loop)."""
        def loop(kp: float, ki: float, kd: float, axis: str) -> PIDLoop:
            return PIDLoop(float(kp), float(ki), float(kd), float(gains.derivative_filter_s),
                           (f"{axis}_kp", f"{axis}_ki", f"{axis}_kd"))

        return PIDLinearisation(depth=loop(gains.depth_kp, gains.depth_ki, gains.depth_kd, "depth"),
                                pitch=loop(gains.pitch_kp, gains.pitch_ki, gains.pitch_kd, "pitch"))

    @classmethod
    def depth_authority_terms(cls, gains: PIDGains, *, error_m: float, horizon_s: float,
                              floats_up: bool) -> DepthLaw:
        """``Kp e + min(Ki e T, depth_integral_limit_n)``; the derivative of a constant error is 0."""
        return DepthLaw((AuthorityTerm("P", gains.depth_kp * error_m, ("depth_kp",)),
                         integral_authority("I", gains.depth_ki, error_m, horizon_s, gains.depth_integral_limit_n,
                                            "depth_ki", "depth_integral_limit_n")))

    def reset(self) -> None:
        self.depth = PIDAxis()
        self.pitch = PIDAxis()
        self._last_depth: tuple[float, float] | None = None  # (t_s, depth_m) of the last valid sample

    def _depth_rate(self, sample: SensorSample) -> float:
        """The depth rate the derivative uses [m/s] (see ``PIDGains.depth_derivative``)."""
        if self.gains.depth_derivative == "observer":
            return sample.depth_rate_mps
        last, self._last_depth = self._last_depth, (sample.t_s, sample.depth_m)
        if last is None or not sample.t_s > last[0]:
            return 0.0  # no previous sample yet: no kick on the first period
        return (sample.depth_m - last[1]) / (sample.t_s - last[0])

    def _errors(self, sample: SensorSample, ref: Reference) -> tuple[float, float, float, float]:
        return (
            ref.depth_m - sample.depth_m,
            ref.depth_rate_mps - self._depth_rate(sample),
            ref.pitch_rad - sample.pitch_rad,
            ref.pitch_rate_radps - sample.pitch_rate_radps,
        )

    def engage(self, sample: SensorSample, current_output: Wrench, reference: Reference | None = None) -> None:
        ref = reference or Reference.hold(sample.depth_m, sample.pitch_rad)
        ez, ez_dot, et, et_dot = self._errors(sample, ref)
        g = self.gains
        self.depth.engage(current_output.tau_z_n, ez, ez_dot, kp=g.depth_kp, kd=g.depth_kd,
                          integral_limit=g.depth_integral_limit_n)
        self.pitch.engage(current_output.tau_theta_nm, et, et_dot, kp=g.pitch_kp, kd=g.pitch_kd,
                          integral_limit=g.pitch_integral_limit_nm)

    def step(self, sample: SensorSample, reference: Reference) -> Wrench:
        if not sample.valid:
            return Wrench(self.depth.output, self.pitch.output)
        g = self.gains
        dt = self.context.period_s
        ez, ez_dot, et, et_dot = self._errors(sample, reference)
        sat_z, sat_t = self._saturated
        tau_z = self.depth.update(ez, ez_dot, kp=g.depth_kp, ki=g.depth_ki, kd=g.depth_kd, dt=dt,
                                  filter_s=g.derivative_filter_s, integral_limit=g.depth_integral_limit_n,
                                  saturated=sat_z, anti_windup=g.anti_windup)
        tau_t = self.pitch.update(et, et_dot, kp=g.pitch_kp, ki=g.pitch_ki, kd=g.pitch_kd, dt=dt,
                                  filter_s=g.derivative_filter_s, integral_limit=g.pitch_integral_limit_nm,
                                  saturated=sat_t, anti_windup=g.anti_windup)
        return Wrench(tau_z, tau_t)

    def internal_state(self) -> dict[str, float]:
        return {
            "pid_depth_integral_n": self.depth.integral,
            "pid_depth_derivative_n": self.depth.derivative,
            "pid_pitch_integral_nm": self.pitch.integral,
            "pid_pitch_derivative_nm": self.pitch.derivative,
        }
