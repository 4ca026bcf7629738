"""The AC-ROV's sensors (ch. 7.4): pressure depth and a 6-DOF IMU, one packet every 100 ms.

Each channel gets seeded Gaussian noise and quantisation, and the packet is built from the
state ``latency_s`` earlier. The depth rate is not measured: :class:`DepthRateEstimator`
(an alpha-beta observer on the depth samples) estimates it.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from acrov_core.signals import SensorSample

__all__ = ["SensorParams", "DepthRateEstimator", "SensorSuite", "alpha_beta_gains"]

NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class SensorParams(BaseModel):
    """Sensor timing and imperfections (defaults are ours: typical of a MEMS IMU and pressure sensor)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    period_s: float = Field(0.1, gt=0, le=1.0, allow_inf_nan=False, description="Packet period [s] (ch. 7.4: 100 ms)")
    latency_s: NonNegative = Field(0.03, le=1.0, description="Age of the measurements in a packet [s]")
    depth_noise_m: NonNegative = Field(0.002, description="Depth noise standard deviation [m]")
    depth_quantum_m: NonNegative = Field(0.001, description="Depth resolution [m] (0: none)")
    angle_noise_rad: NonNegative = Field(0.003, description="Roll/pitch/yaw noise std [rad]")
    angle_quantum_rad: NonNegative = Field(0.001, description="Angle resolution [rad]")
    rate_noise_radps: NonNegative = Field(0.01, description="Gyro noise std [rad/s]")
    rate_quantum_radps: NonNegative = Field(0.001, description="Gyro resolution [rad/s]")
    dropout_probability: float = Field(0.0, ge=0, le=1, allow_inf_nan=False,
                                       description="Probability that a packet is lost (values repeat, valid=False)")
    depth_rate_accel_std_mps2: float = Field(
        0.1, gt=0, allow_inf_nan=False,
        description="Assumed vertical acceleration std [m/s^2] that sets the depth-rate observer's gains",
    )


def alpha_beta_gains(accel_std: float, noise_std: float, period_s: float) -> tuple[float, float]:
    """Steady-state alpha-beta (constant-velocity Kalman) gains from Kalata's tracking index.

    Parameters
    ----------
    accel_std : float
        Process (acceleration) standard deviation [m/s^2].
    noise_std : float
        Measurement standard deviation [m]; floored so the gains stay below 1.
    period_s : float
        Sample period [s].
    """
    noise = max(noise_std, 1e-4)
    lam = accel_std * period_s * period_s / noise
    r = (4.0 + lam - math.sqrt(8.0 * lam + lam * lam)) / 4.0
    alpha = 1.0 - r * r
    beta = 2.0 * (2.0 - alpha) - 4.0 * math.sqrt(1.0 - alpha)
    return alpha, beta


class DepthRateEstimator:
    """Alpha-beta observer of depth and depth rate from the 10 Hz depth samples.

    On a missing sample it only predicts, so a dropout never injects a spike.
    """

    def __init__(self, alpha: float, beta: float, period_s: float) -> None:
        self.alpha, self.beta, self.period_s = alpha, beta, period_s
        self.depth_m: float | None = None
        self.rate_mps = 0.0

    def reset(self, depth_m: float | None = None, rate_mps: float = 0.0) -> None:
        self.depth_m, self.rate_mps = depth_m, rate_mps

    def update(self, depth_m: float | None) -> float:
        """Feed one sample (None when missing); returns the rate estimate [m/s]."""
        if self.depth_m is None:
            if depth_m is not None:
                self.depth_m = depth_m
            return self.rate_mps
        predicted = self.depth_m + self.period_s * self.rate_mps
        if depth_m is None or not math.isfinite(depth_m):
            self.depth_m = predicted
            return self.rate_mps
        residual = depth_m - predicted
        self.depth_m = predicted + self.alpha * residual
        self.rate_mps += self.beta * residual / self.period_s
        return self.rate_mps


#: Packets' noise drawn per call of the generator when there are no dropouts.
_NOISE_BLOCK = 256


def _quantise(value: float, quantum: float) -> float:
    return round(value / quantum) * quantum if quantum > 0.0 else value


class SensorSuite:
    """Turns true states into sensor packets (noise, quantisation, dropouts) with a seed."""

    def __init__(self, params: SensorParams, *, seed: int) -> None:
        self.params = params
        self._rng = np.random.default_rng(seed)
        alpha, beta = alpha_beta_gains(params.depth_rate_accel_std_mps2, params.depth_noise_m, params.period_s)
        self.estimator = DepthRateEstimator(alpha, beta, params.period_s)
        self._last: SensorSample | None = None
        # Without dropouts the generator draws nothing but the packets' noise, 7 normals each,
        # so drawing them in blocks gives the same numbers (numpy fills a block in the order
        # of successive draws) for one call every _NOISE_BLOCK packets.
        self._block = params.dropout_probability == 0.0
        self._noise: list[float] = []
        self._next = 0

    def measure(self, t_s: float, depth_m: float, euler: tuple[float, float, float],
                euler_rates: tuple[float, float, float], xy_m: tuple[float, float]) -> SensorSample:
        """One packet at ``t_s`` from the (already delayed) true values."""
        p = self.params
        if self._block:
            if self._next + 7 > len(self._noise):
                self._noise = self._rng.standard_normal(7 * _NOISE_BLOCK).tolist()
                self._next = 0
            k = self._next
            noise = self._noise[k:k + 7]
            self._next = k + 7
        else:
            noise = self._rng.standard_normal(7).tolist()
        dropped = p.dropout_probability > 0.0 and self._rng.random() < p.dropout_probability
        if dropped and self._last is not None:
            self.estimator.update(None)
            last = self._last
            sample = SensorSample(
                t_s=t_s, depth_m=last.depth_m, roll_rad=last.roll_rad, pitch_rad=last.pitch_rad,
                yaw_rad=last.yaw_rad, depth_rate_mps=self.estimator.rate_mps, roll_rate_radps=last.roll_rate_radps,
                pitch_rate_radps=last.pitch_rate_radps, yaw_rate_radps=last.yaw_rate_radps,
                x_m=last.x_m, y_m=last.y_m, valid=False,
            )
            return sample
        depth = _quantise(depth_m + p.depth_noise_m * noise[0], p.depth_quantum_m)
        # _quantise inline and unrolled (a call or a comprehension per value costs more than
        # the arithmetic), the same operations.
        sa, qa = p.angle_noise_rad, p.angle_quantum_rad
        roll, pitch, yaw = euler[0] + sa * noise[1], euler[1] + sa * noise[2], euler[2] + sa * noise[3]
        if qa > 0.0:
            roll, pitch, yaw = round(roll / qa) * qa, round(pitch / qa) * qa, round(yaw / qa) * qa
        sr, qr = p.rate_noise_radps, p.rate_quantum_radps
        dphi, dtheta, dpsi = (euler_rates[0] + sr * noise[4], euler_rates[1] + sr * noise[5],
                              euler_rates[2] + sr * noise[6])
        if qr > 0.0:
            dphi, dtheta, dpsi = round(dphi / qr) * qr, round(dtheta / qr) * qr, round(dpsi / qr) * qr
        rate = self.estimator.update(depth)
        sample = SensorSample(
            t_s=t_s, depth_m=depth, roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw,
            depth_rate_mps=rate, roll_rate_radps=dphi, pitch_rate_radps=dtheta, yaw_rate_radps=dpsi,
            x_m=xy_m[0], y_m=xy_m[1], valid=True,
        )
        self._last = sample
        return sample

    def noise_of(self, packets: int) -> np.ndarray | None:
        """The standard normal draws of the next ``packets`` :meth:`measure` calls, as they would draw them.

        For a compiled loop that measures in place of this suite: the generator is advanced
        exactly as ``packets`` calls of :meth:`measure` advance it (the same blocks of
        ``7 * _NOISE_BLOCK`` draws at the same packets), so the packets after the loop draw the
        same numbers as they would have.

        Parameters
        ----------
        packets : int
            How many packets the caller will measure.

        Returns
        -------
        numpy.ndarray or None
            ``(packets, 7)`` float64: depth, three angles and three rates, in units of each
            channel's standard deviation. None with dropouts (each packet then also draws a
            uniform, and this suite keeps measuring them itself).
        """
        if not self._block:
            return None
        rows: list[np.ndarray] = []
        k, buffer = self._next, self._noise
        left = packets
        while left > 0:
            if k + 7 > len(buffer):  # measure()'s refill, at the same packet
                buffer = self._rng.standard_normal(7 * _NOISE_BLOCK).tolist()
                k = 0
            take = min(left, (len(buffer) - k) // 7)
            rows.append(np.array(buffer[k:k + 7 * take]).reshape(take, 7))
            k += 7 * take
            left -= take
        self._noise, self._next = buffer, k
        return np.concatenate(rows) if rows else np.zeros((0, 7))

    def resume_after(self, sample: SensorSample, depth_estimate_m: float | None, rate_mps: float) -> None:
        """Take over the state a compiled loop left: its last packet and the depth-rate observer's estimates."""
        self._last = sample
        self.estimator.reset(depth_estimate_m, rate_mps)
