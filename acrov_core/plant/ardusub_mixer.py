"""ArduSub's pilot-input path and motor mixer for the vectored-6DOF frame (the BlueROV2 Heavy), and its inverse.

Written from ArduPilot's source (read, not copied; docs/ardusub.md lists each function):

- ``ArduSub/mode_manual.cpp`` ``ModeManual::run``: in MANUAL each axis is its RC channel's
  ``norm_input()`` (roll, pitch, throttle, forward, lateral), yaw times ``ACRO_YAW_P / 4.5``;
- ``libraries/RC_Channel/RC_Channel.cpp`` ``RC_Channel::norm_input``: ``(pwm - trim) / (max - trim)``
  above the trim, ``(pwm - trim) / (trim - min)`` below, clipped to [-1, 1] (1100/1500/1900 us);
- ``libraries/AP_Motors/AP_Motors6DOF.cpp`` ``setup_motors`` (``SUB_FRAME_VECTORED_6DOF``: the factors of
  :data:`VECTORED_6DOF_FACTORS`), ``output_armed_stabilizing_vectored_6dof`` (roll, pitch and throttle
  mixed on the vertical motors, yaw, forward and lateral on the horizontal ones, each group divided by
  its largest magnitude when that exceeds 1, then each motor clipped to [-1, 1]) and
  ``calc_thrust_to_pwm`` (``1500 + out * 400`` with MOT_PWM_MIN/MAX 1100/1900, truncated to an integer);
- ``ArduSub/joystick.cpp`` ``Sub::transform_manual_control_to_rc_override``: MANUAL_CONTROL's x, y, r
  (-1000..1000) scaled by ``0.4 gain`` around 1500, z (0..1000) by ``0.8 gain JS_THR_GAIN`` around
  ``1500 - 500 * that``, each channel clipped to 1100..1900; pitch and roll stay at 1500 (their trims).

The inverse (:func:`channels_for_outputs`) is what the ArduSub backend sends: the RC override whose
mixed outputs are, in the least-squares sense, the normalised motor outputs our allocation asked.
Motor outputs are normalised thrust inputs u in [-1, 1] (the plant file's T200 curve input,
``(PWM - 1500) / 400``). Motor order M1-M8 is ArduSub's (and the plant file's).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from .thruster_geometry import ThrustCurve

__all__ = ["VECTORED_6DOF_FACTORS", "PilotInputs", "ChannelRange", "RC_RANGE", "NEUTRAL_US", "ACRO_YAW_P_DEFAULT",
           "norm_input", "inputs_from_channels", "mix_vectored_6dof", "thrust_to_pwm", "pwm_to_output",
           "manual_control_to_channels", "channels_for_outputs", "outputs_for_channels", "pwm_for_channels",
           "output_for_thrust"]

#: Per motor M1-M8: (roll, pitch, yaw, throttle, forward, lateral) factors, AP_Motors6DOF::setup_motors,
#: case SUB_FRAME_VECTORED_6DOF.
VECTORED_6DOF_FACTORS: tuple[tuple[float, float, float, float, float, float], ...] = (
    (0.0, 0.0, 1.0, 0.0, -1.0, 1.0),
    (0.0, 0.0, -1.0, 0.0, -1.0, -1.0),
    (0.0, 0.0, -1.0, 0.0, 1.0, 1.0),
    (0.0, 0.0, 1.0, 0.0, 1.0, -1.0),
    (1.0, -1.0, 0.0, -1.0, 0.0, 0.0),
    (-1.0, -1.0, 0.0, -1.0, 0.0, 0.0),
    (1.0, 1.0, 0.0, -1.0, 0.0, 0.0),
    (-1.0, 1.0, 0.0, -1.0, 0.0, 0.0),
)
_F = np.array(VECTORED_6DOF_FACTORS, dtype=float)
_VERTICAL = [4, 5, 6, 7]      # motors with roll/pitch/throttle factors
_HORIZONTAL = [0, 1, 2, 3]    # motors with yaw/forward/lateral factors
_RPT = [0, 1, 3]              # columns roll, pitch, throttle
_YFL = [2, 4, 5]              # columns yaw, forward, lateral

NEUTRAL_US = 1500
#: A force this small is no force (the allocation's rounding): neutral, not the dead band's edge [N].
_NO_FORCE_N = 1e-6
#: ArduSub's ACRO_YAW_P default (ArduSub/config.h ACRO_YAW_P): MANUAL's yaw scale is ACRO_YAW_P / this.
ACRO_YAW_P_DEFAULT = 4.5


class ChannelRange(NamedTuple):
    """An RC channel's calibration (RCn_MIN, RCn_TRIM, RCn_MAX) [us]."""

    min_us: int = 1100
    trim_us: int = 1500
    max_us: int = 1900


RC_RANGE = ChannelRange()


class PilotInputs(NamedTuple):
    """ArduSub's six normalised pilot inputs, as ``ModeManual::run`` hands them to the motors, in [-1, 1]."""

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    throttle: float = 0.0
    forward: float = 0.0
    lateral: float = 0.0


def norm_input(pwm_us: float, rc: ChannelRange = RC_RANGE) -> float:
    """``RC_Channel::norm_input``: a channel's PWM [us] as a value in [-1, 1] around its trim."""
    if pwm_us < rc.trim_us:
        if rc.min_us >= rc.trim_us:
            return 0.0
        value = (pwm_us - rc.trim_us) / (rc.trim_us - rc.min_us)
    else:
        if rc.max_us <= rc.trim_us:
            return 0.0
        value = (pwm_us - rc.trim_us) / (rc.max_us - rc.trim_us)
    return max(-1.0, min(1.0, value))


def inputs_from_channels(channels_us: Sequence[float], *, acro_yaw_p: float = ACRO_YAW_P_DEFAULT,
                         rc: ChannelRange = RC_RANGE) -> PilotInputs:
    """MANUAL's inputs from RC channels 1-6 (pitch, roll, throttle, yaw, forward, lateral) [us].

    ``ModeManual::run``: the throttle goes through ``(norm + 1) / 2`` and the mixer's
    ``get_throttle_bidirectional`` (``2 (t - 0.5)``), which gives back the channel's norm.
    """
    pitch, roll, throttle, yaw, forward, lateral = (norm_input(c, rc) for c in channels_us[:6])
    return PilotInputs(roll=roll, pitch=pitch, yaw=yaw * acro_yaw_p / ACRO_YAW_P_DEFAULT, throttle=throttle,
                       forward=forward, lateral=lateral)


def mix_vectored_6dof(inputs: PilotInputs, *, direction: Sequence[float] = (1.0,) * 8) -> np.ndarray:
    """``output_armed_stabilizing_vectored_6dof``: the eight motor outputs in [-1, 1].

    ``direction`` is MOT_n_DIRECTION (1 or -1 each). The throttle is first held to [-1, 1]
    (``_throttle_thrust_max`` is 1 without a current limit).
    """
    roll, pitch, yaw, throttle, forward, lateral = inputs
    throttle = max(-1.0, min(1.0, throttle))
    rpt = _F[:, 0] * roll + _F[:, 1] * pitch + _F[:, 3] * throttle
    yfl = _F[:, 2] * yaw + _F[:, 4] * forward + _F[:, 5] * lateral
    rpt_max = max(1.0, float(np.max(np.abs(rpt))))
    yfl_max = max(1.0, float(np.max(np.abs(yfl))))
    out = np.asarray(direction, dtype=float) * (rpt / rpt_max + yfl / yfl_max)
    return np.clip(out, -1.0, 1.0)


def thrust_to_pwm(output: float, *, pwm_min_us: int = 1100, pwm_max_us: int = 1900) -> int:
    """``calc_thrust_to_pwm``: 1500 + output x range, the C++ conversion to int16 (truncation toward zero)."""
    span = (pwm_max_us - NEUTRAL_US) if output > 0 else (NEUTRAL_US - pwm_min_us)
    return int(math.trunc(NEUTRAL_US + output * span))


def pwm_to_output(pwm_us: float) -> float:
    """A motor's PWM [us] as the thrust curve's normalised input u = (PWM - 1500) / 400, in [-1, 1]."""
    return max(-1.0, min(1.0, (pwm_us - NEUTRAL_US) / 400.0))


def pwm_for_channels(channels_us: Sequence[float], *, acro_yaw_p: float = ACRO_YAW_P_DEFAULT) -> list[int]:
    """The eight PWMs [us] that MANUAL outputs, armed, for RC channels 1-6 (the emulated ArduSub's path)."""
    out = mix_vectored_6dof(inputs_from_channels(channels_us, acro_yaw_p=acro_yaw_p))
    return [thrust_to_pwm(float(o)) for o in out]


def outputs_for_channels(channels_us: Sequence[float], *, acro_yaw_p: float = ACRO_YAW_P_DEFAULT) -> np.ndarray:
    """The eight normalised outputs of those PWMs (what the thrusters are driven with)."""
    return np.array([pwm_to_output(p) for p in pwm_for_channels(channels_us, acro_yaw_p=acro_yaw_p)])


def manual_control_to_channels(x: int, y: int, z: int, r: int, *, gain: float = 0.5,
                               throttle_gain: float = 1.0) -> tuple[int, int, int, int, int, int]:
    """``transform_manual_control_to_rc_override`` without buttons or trims: RC channels 1-6 [us].

    ``gain`` is the pilot gain (JS_GAIN_DEFAULT, 0.5 at boot); ``throttle_gain`` JS_THR_GAIN.
    """
    rpy_scale = 0.4 * gain
    throttle_scale = 0.8 * gain * throttle_gain
    throttle_base = int(NEUTRAL_US - 500 * throttle_scale)  # an int16_t in the source

    def clip(v: float) -> int:
        return max(1100, min(1900, int(math.trunc(v))))

    return (1500, 1500, clip(z * throttle_scale + throttle_base), clip(r * rpy_scale + NEUTRAL_US),
            clip(x * rpy_scale + NEUTRAL_US), clip(y * rpy_scale + NEUTRAL_US))


def _channel_us(value: float) -> int:
    return max(1100, min(1900, int(round(NEUTRAL_US + 400.0 * max(-1.0, min(1.0, value))))))


def channels_for_outputs(outputs: Sequence[float] | np.ndarray, *, acro_yaw_p: float = ACRO_YAW_P_DEFAULT
                         ) -> tuple[int, int, int, int, int, int]:
    """RC channels 1-6 [us] whose MANUAL mix gives the eight normalised ``outputs`` (least squares).

    Each group of four motors is three factor columns of +-1 with orthogonal columns (each of
    squared norm 4), so the least-squares inputs are the columns' projections: ``F^T u / 4``.
    What a group cannot make (the fourth, twisting, combination of four motors) is the part that
    is left; the backend reports it as the asked-vs-commanded difference.
    """
    u = np.asarray(outputs, dtype=float)
    roll, pitch, throttle = (_F[_VERTICAL][:, _RPT].T @ u[_VERTICAL]) / 4.0
    yaw, forward, lateral = (_F[_HORIZONTAL][:, _YFL].T @ u[_HORIZONTAL]) / 4.0
    yaw_channel = yaw * ACRO_YAW_P_DEFAULT / acro_yaw_p if acro_yaw_p > 0 else 0.0
    return (_channel_us(pitch), _channel_us(roll), _channel_us(throttle), _channel_us(yaw_channel),
            _channel_us(forward), _channel_us(lateral))


def output_for_thrust(curve: ThrustCurve, force_n: float) -> float:
    """The normalised input u in [-1, 1] that gives ``force_n`` [N] on ``curve``, 0 (neutral) for no force.

    A measured curve is flat at 0 N over its dead band (the T200's +-28 us): a positive force is
    looked up on the branch above it, a negative one below, and no force is the neutral 1500 us,
    not the band's edge that a plain interpolation of the whole table would pick.
    """
    if not math.isfinite(force_n) or abs(force_n) < _NO_FORCE_N:
        return 0.0
    u, f = curve._samples()
    keep = (u >= 0.0) & (f >= 0.0) if force_n > 0 else (u <= 0.0) & (f <= 0.0)
    ub, fb = u[keep], f[keep]
    if ub.size < 2:
        return curve.input_for(force_n)
    if force_n > 0:
        start = int(np.flatnonzero(fb <= 0.0)[-1]) if np.any(fb <= 0.0) else 0
        return float(np.interp(force_n, fb[start:], ub[start:]))
    stop = int(np.flatnonzero(fb >= 0.0)[0]) + 1 if np.any(fb >= 0.0) else fb.size
    return float(np.interp(force_n, fb[:stop], ub[:stop]))
