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

from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..signals import Reference, SensorSample, Wrench
from .base import AuthorityTerm, Axis, Controller, DepthLaw, Linearisation
from .kernel import entry, kernel
from .pid_axis import AXIS_SIZE, DERIVATIVE, INTEGRAL, OUTPUT, PIDAxis, pid_axis_engage, pid_axis_update

__all__ = ["PIDGains", "PIDController", "PIDAxis", "PIDLoop", "PIDLinearisation", "integral_authority",
           "pid_params", "pid_load", "pid_step", "pid_engage", "PARAM_SIZE", "STATE_SIZE", "IO_SIZE"]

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


# --------------------------------------------------------------------------------------
# The law as kernels over arrays (:mod:`.kernel`)
# --------------------------------------------------------------------------------------
# Parameters (pid_params): the gains per axis, the shared filter, the bounds, the flags, dt.
_DKP, _DKI, _DKD, _PKP, _PKI, _PKD, _FILTER, _DLIM, _PLIM, _ANTI_WINDUP, _DIFFERENCE, _DT = range(12)
PARAM_SIZE = 12
# State: the depth channel, the pitch channel (pid_axis' three floats each), the last valid depth sample.
_DEPTH, _PITCH = 0, AXIS_SIZE
_HAS_LAST, _LAST_T, _LAST_DEPTH = 2 * AXIS_SIZE, 2 * AXIS_SIZE + 1, 2 * AXIS_SIZE + 2
STATE_SIZE = 2 * AXIS_SIZE + 3
# Inputs: the packet, the reference, the axes' saturation, the output to take over (engage).
_VALID, _T, _Z, _Z_RATE, _THETA, _THETA_RATE, _R_Z, _R_Z_RATE, _R_THETA, _R_THETA_RATE = range(10)
_SAT_Z, _SAT_THETA, _TAKE_Z, _TAKE_THETA = 10, 11, 12, 13
IO_SIZE = 14
# The internal state's entries (PIDController.internal_state) and their state slots.
_INTERNALS = (("pid_depth_integral_n", _DEPTH + INTEGRAL), ("pid_depth_derivative_n", _DEPTH + DERIVATIVE),
              ("pid_pitch_integral_nm", _PITCH + INTEGRAL), ("pid_pitch_derivative_nm", _PITCH + DERIVATIVE))


def pid_params(gains: PIDGains, period_s: float) -> np.ndarray:
    """The kernels' parameter vector of ``gains`` at the control period ``period_s`` [s]."""
    return np.array([gains.depth_kp, gains.depth_ki, gains.depth_kd, gains.pitch_kp, gains.pitch_ki, gains.pitch_kd,
                     gains.derivative_filter_s, gains.depth_integral_limit_n, gains.pitch_integral_limit_nm,
                     float(gains.anti_windup), float(gains.depth_derivative == "difference"), period_s],
                    dtype=np.float64)


@kernel
def _depth_rate(p: np.ndarray, s: np.ndarray, io: np.ndarray) -> float:
    """The depth rate the derivative uses [m/s] (``PIDGains.depth_derivative``); remembers the sample."""
    observed: float = io[_Z_RATE]
    if p[_DIFFERENCE] == 0.0:
        return observed
    had, last_t, last_z = s[_HAS_LAST], s[_LAST_T], s[_LAST_DEPTH]
    s[_HAS_LAST], s[_LAST_T], s[_LAST_DEPTH] = 1.0, io[_T], io[_Z]
    if had == 0.0 or not io[_T] > last_t:
        return 0.0  # no previous sample yet: no kick on the first period
    rate: float = (io[_Z] - last_z) / (io[_T] - last_t)
    return rate


@kernel
def pid_load(io: np.ndarray, valid: float, t_s: float, depth_m: float, depth_rate_mps: float, pitch_rad: float,
             pitch_rate_radps: float, ref_depth_m: float, ref_depth_rate_mps: float, ref_pitch_rad: float,
             ref_pitch_rate_radps: float, saturated_z: float, saturated_theta: float) -> None:
    """:meth:`PIDController._load` in a kernel: a period's packet, reference and cut axes (1.0 / 0.0) into ``io``."""
    io[_VALID], io[_T], io[_Z], io[_Z_RATE], io[_THETA], io[_THETA_RATE] = (
        valid, t_s, depth_m, depth_rate_mps, pitch_rad, pitch_rate_radps)
    io[_R_Z], io[_R_Z_RATE], io[_R_THETA], io[_R_THETA_RATE] = (
        ref_depth_m, ref_depth_rate_mps, ref_pitch_rad, ref_pitch_rate_radps)
    io[_SAT_Z], io[_SAT_THETA] = saturated_z, saturated_theta


@entry("void(float64[::1], float64[::1], float64[::1])")
def pid_step(p: np.ndarray, s: np.ndarray, io: np.ndarray) -> None:
    """One period: the outputs are left at ``s[OUTPUT]`` (depth) and ``s[3 + OUTPUT]`` (pitch).

    An invalid packet holds both outputs and freezes the state.
    """
    if io[_VALID] == 0.0:
        return
    ez = io[_R_Z] - io[_Z]
    ez_dot = io[_R_Z_RATE] - _depth_rate(p, s, io)
    et = io[_R_THETA] - io[_THETA]
    et_dot = io[_R_THETA_RATE] - io[_THETA_RATE]
    anti_windup = p[_ANTI_WINDUP] != 0.0
    pid_axis_update(s, _DEPTH, ez, ez_dot, p[_DKP], p[_DKI], p[_DKD], p[_DT], p[_FILTER], p[_DLIM],
                    io[_SAT_Z] != 0.0, anti_windup, True)
    pid_axis_update(s, _PITCH, et, et_dot, p[_PKP], p[_PKI], p[_PKD], p[_DT], p[_FILTER], p[_PLIM],
                    io[_SAT_THETA] != 0.0, anti_windup, True)


@entry("void(float64[::1], float64[::1], float64[::1])")
def pid_engage(p: np.ndarray, s: np.ndarray, io: np.ndarray) -> None:
    """Bumpless take-over: the integral terms that make the output ``io``'s take-over wrench now."""
    ez = io[_R_Z] - io[_Z]
    ez_dot = io[_R_Z_RATE] - _depth_rate(p, s, io)
    et = io[_R_THETA] - io[_THETA]
    et_dot = io[_R_THETA_RATE] - io[_THETA_RATE]
    pid_axis_engage(s, _DEPTH, io[_TAKE_Z], ez, ez_dot, p[_DKP], p[_DKD], p[_DLIM])
    pid_axis_engage(s, _PITCH, io[_TAKE_THETA], et, et_dot, p[_PKP], p[_PKD], p[_PLIM])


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
        self._p = pid_params(self.gains, self.context.period_s)
        self._s = np.zeros(STATE_SIZE)
        self._io = np.zeros(IO_SIZE)
        self.depth = PIDAxis(self._s, _DEPTH)
        self.pitch = PIDAxis(self._s, _PITCH)

    def _on_gains_changed(self, old: PIDGains, new: PIDGains) -> None:
        self._p = pid_params(new, self.context.period_s)

    def _load(self, sample: SensorSample, ref: Reference) -> np.ndarray:
        """The kernels' inputs of this period (one numpy call: a tuple into the slice)."""
        io = self._io
        sat_z, sat_t = self._saturated
        io[:_TAKE_Z] = (sample.valid, sample.t_s, sample.depth_m, sample.depth_rate_mps, sample.pitch_rad,
                        sample.pitch_rate_radps, ref.depth_m, ref.depth_rate_mps, ref.pitch_rad,
                        ref.pitch_rate_radps, sat_z, sat_t)
        return io

    def engage(self, sample: SensorSample, current_output: Wrench, reference: Reference | None = None) -> None:
        io = self._load(sample, reference or Reference.hold(sample.depth_m, sample.pitch_rad))
        io[_TAKE_Z], io[_TAKE_THETA] = current_output.tau_z_n, current_output.tau_theta_nm
        self._k.pid_engage(self._p, self._s, io)

    def step(self, sample: SensorSample, reference: Reference) -> Wrench:
        s = self._s
        self._k.pid_step(self._p, s, self._load(sample, reference))
        return Wrench(s.item(_DEPTH + OUTPUT), s.item(_PITCH + OUTPUT))

    def internal_state(self) -> dict[str, float]:
        s = self._s
        return {name: s.item(i) for name, i in _INTERNALS}

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The parameter and state vectors :func:`pid_step` runs on (the state is this controller's own)."""
        return self._p, self._s

    @staticmethod
    def internal_columns(states: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`internal_state` of each row of ``states`` (periods, STATE_SIZE), as columns."""
        return {name: states[:, i].copy() for name, i in _INTERNALS}
