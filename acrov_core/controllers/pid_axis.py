"""One PID channel as kernels: the PID autopilot's axes and the extended L1's augmentation (eq. 6.2).

A channel's state is three floats of a float64 array, from ``offset``: the integral term, the
filtered derivative term and the last output ([N] or [N m]). :func:`pid_axis_update`,
:func:`pid_axis_engage` and :func:`pid_axis_prime` are kernels (:mod:`.kernel`): the controllers'
entry points call them, compiled or not, and :class:`PIDAxis` owns one channel for Python callers.
"""

from __future__ import annotations

import math

import numpy as np

from .kernel import kernel, py_max, py_min

__all__ = ["INTEGRAL", "DERIVATIVE", "OUTPUT", "AXIS_SIZE", "pid_axis_update", "pid_axis_engage", "pid_axis_prime",
           "PIDAxis"]

#: Offsets of a channel's floats in its state array.
INTEGRAL, DERIVATIVE, OUTPUT = 0, 1, 2
AXIS_SIZE = 3


@kernel
def pid_axis_update(s: np.ndarray, o: int, error: float, error_rate: float, kp: float, ki: float, kd: float,
                    dt: float, filter_s: float, integral_limit: float, saturated: bool, anti_windup: bool,
                    integrate: bool) -> float:
    """One period of the channel at ``s[o:o + 3]``; returns the output [N or N m].

    ``integrate=False`` freezes the integrator (conditional integration); with ``anti_windup``
    the integrator may only shrink while ``saturated`` (AC_PID). A non-finite error holds the
    output and freezes the state.
    """
    held: float = s[o + OUTPUT]
    if not (math.isfinite(error) and math.isfinite(error_rate)):
        return held
    alpha = 1.0 if filter_s <= 0.0 else dt / (filter_s + dt)
    s[o + DERIVATIVE] += alpha * (kd * error_rate - s[o + DERIVATIVE])
    increment = ki * error * dt
    integral = s[o + INTEGRAL]
    grows = increment * integral > 0.0 or integral == 0.0
    if integrate and not (anti_windup and saturated and grows):
        s[o + INTEGRAL] = py_max(-integral_limit, py_min(integral_limit, integral + increment))
    output: float = kp * error + s[o + INTEGRAL] + s[o + DERIVATIVE]
    s[o + OUTPUT] = output
    return output


@kernel
def pid_axis_engage(s: np.ndarray, o: int, output: float, error: float, error_rate: float, kp: float, kd: float,
                    integral_limit: float) -> None:
    """Choose the integral term so that the output equals ``output`` now (bumpless)."""
    s[o + DERIVATIVE] = kd * error_rate
    s[o + INTEGRAL] = py_max(-integral_limit, py_min(integral_limit, output - kp * error - s[o + DERIVATIVE]))
    s[o + OUTPUT] = kp * error + s[o + INTEGRAL] + s[o + DERIVATIVE]


@kernel
def pid_axis_prime(s: np.ndarray, o: int, output: float, error: float, error_rate: float, kp: float, ki: float,
                   kd: float, dt: float, integral_limit: float) -> None:
    """Choose the state so that the *next* :func:`pid_axis_update` with these errors returns ``output``."""
    pid_axis_engage(s, o, output - ki * error * dt, error, error_rate, kp, kd, integral_limit)
    s[o + OUTPUT] = output


class PIDAxis:
    """One PID channel over three floats of a state array (its own unless given one and an offset).

    Shared by the PID autopilot and the extended L1's PID augmentation (eq. 6.2); the
    arithmetic is the kernels' (:func:`pid_axis_update`), run interpreted.
    """

    __slots__ = ("state", "offset")

    def __init__(self, state: np.ndarray | None = None, offset: int = 0) -> None:
        self.state = np.zeros(AXIS_SIZE) if state is None else state
        self.offset = offset

    @property
    def integral(self) -> float:
        """The integral term [N or N m]."""
        return float(self.state[self.offset + INTEGRAL])

    @integral.setter
    def integral(self, value: float) -> None:
        self.state[self.offset + INTEGRAL] = value

    @property
    def derivative(self) -> float:
        """The filtered derivative term [N or N m]."""
        return float(self.state[self.offset + DERIVATIVE])

    @derivative.setter
    def derivative(self, value: float) -> None:
        self.state[self.offset + DERIVATIVE] = value

    @property
    def output(self) -> float:
        """The last output [N or N m]."""
        return float(self.state[self.offset + OUTPUT])

    @output.setter
    def output(self, value: float) -> None:
        self.state[self.offset + OUTPUT] = value

    def update(self, error: float, error_rate: float, *, kp: float, ki: float, kd: float, dt: float,
               filter_s: float, integral_limit: float, saturated: bool = False, anti_windup: bool = False,
               integrate: bool = True) -> float:
        """One period (:func:`pid_axis_update`); ``integrate=False`` freezes the integrator."""
        return float(pid_axis_update(self.state, self.offset, error, error_rate, kp, ki, kd, dt, filter_s,
                                     integral_limit, saturated, anti_windup, integrate))

    def engage(self, output: float, error: float, error_rate: float, *, kp: float, kd: float,
               integral_limit: float) -> None:
        """Choose the integral term so that the output equals ``output`` now (bumpless)."""
        pid_axis_engage(self.state, self.offset, output, error, error_rate, kp, kd, integral_limit)

    def prime(self, output: float, error: float, error_rate: float, *, kp: float, ki: float, kd: float, dt: float,
              integral_limit: float) -> None:
        """Choose the state so that the *next* :meth:`update` with these errors returns ``output``."""
        pid_axis_prime(self.state, self.offset, output, error, error_rate, kp, ki, kd, dt, integral_limit)
