"""Run a roll-disk scenario: the plant and App. A.4's controller in a loop, and the run's summary.

The summary is App. A.5's figures as numbers (a schema apart from Table 8.3's metrics):
each attitude's range, each thruster motor's torque range and top speed, the disk's top
speed and the share of control periods in which its motor could not give the torque the
roll compensation asked (:attr:`RollDiskRun.disk_saturated`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import DISK
from .controller import RollDiskController
from .dynamics import RollDiskPlant
from .scenario import RollDiskScenario

__all__ = ["RollDiskRun", "run_roll_disk", "run_roll_disk_scenario"]


@dataclass(frozen=True)
class RollDiskRun:
    """One run's time series, one row per control period.

    Attributes
    ----------
    t_s : (n,) time [s]
    attitude_rad : (n, 3) roll, pitch, yaw [rad]
    reference_rad : (n, 2) desired pitch and yaw [rad]
    torques_nm : (n, 5) applied motor torques, thrusters 1-4 then the disk's motor [N m]
    speeds_radps : (n, 5) motor speeds [rad/s]
    disk_saturated : (n,) the disk motor gave less than asked
    """

    scenario: str
    gyroscopic: bool
    disk: str
    t_s: np.ndarray
    attitude_rad: np.ndarray
    reference_rad: np.ndarray
    torques_nm: np.ndarray
    speeds_radps: np.ndarray
    disk_saturated: np.ndarray

    def summary(self) -> dict[str, Any]:
        """The run's ranges as the issue's JSON schema (SI units, radians)."""
        def rng(x: np.ndarray) -> dict[str, float]:
            lo, hi = float(np.min(x)), float(np.max(x))
            return {"min_rad": lo, "max_rad": hi, "peak_to_peak_rad": hi - lo}

        motors = [{"torque_min_nm": float(np.min(self.torques_nm[:, i])),
                   "torque_max_nm": float(np.max(self.torques_nm[:, i])),
                   "speed_max_radps": float(np.max(np.abs(self.speeds_radps[:, i])))} for i in range(DISK)]
        return {
            "scenario": self.scenario,
            "gyroscopic": self.gyroscopic,
            "disk_size": self.disk,
            "roll": rng(self.attitude_rad[:, 0]),
            "pitch": rng(self.attitude_rad[:, 1]),
            "yaw": rng(self.attitude_rad[:, 2]),
            "motors": motors,
            "disk": {"speed_max_radps": float(np.max(np.abs(self.speeds_radps[:, DISK]))),
                     "saturation_fraction": float(np.mean(self.disk_saturated)),
                     "torque_min_nm": float(np.min(self.torques_nm[:, DISK])),
                     "torque_max_nm": float(np.max(self.torques_nm[:, DISK]))},
        }


def run_roll_disk(scenario: RollDiskScenario, *, gyroscopic: bool, duration_s: float | None = None) -> RollDiskRun:
    """Fly ``scenario`` with the gyroscopic torques on or off.

    Parameters
    ----------
    scenario : RollDiskScenario
    gyroscopic : bool
        Model the rotors' gyroscopic torques (A.3.2, A.5.4).
    duration_s : float, optional
        Overrides the scenario's duration [s].
    """
    params = scenario.params(gyroscopic=gyroscopic)
    control = scenario.controller
    traj = scenario.trajectory
    plant = RollDiskPlant(params, yaw_rad=traj.at(0.0).yaw_rad)
    controller = RollDiskController(params, control)
    period = control.period_s
    sub = max(1, int(round(period / scenario.plant_dt_s)))
    dt = period / sub
    n = int(round((duration_s if duration_s is not None else scenario.duration_s) / period))
    t = np.empty(n)
    att = np.empty((n, 3))
    ref = np.empty((n, 2))
    tq = np.empty((n, 5))
    sp = np.empty((n, 5))
    sat = np.zeros(n, dtype=bool)
    for k in range(n):
        now = k * period
        r = traj.at(now)
        s = plant.state
        decision = controller.step(s[3:6], s[9:12], plant.speeds_radps, r)
        t[k], ref[k] = now, (r.pitch_rad, r.yaw_rad)
        att[k] = s[3:6]
        sp[k] = plant.speeds_radps
        for _ in range(sub):
            plant.advance(decision.torques_nm, dt)
        tq[k] = plant.torques_nm  # as the motors gave them (their torque-speed line)
        sat[k] = decision.disk_saturated
        if not all(math.isfinite(x) for x in plant.state):
            raise FloatingPointError(f"{scenario.name}: the simulation diverged at t = {now:.2f} s")
    return RollDiskRun(scenario.name, gyroscopic, scenario.disk, t, att, ref, tq, sp, sat)


def run_roll_disk_scenario(scenario: RollDiskScenario, *, duration_s: float | None = None) -> list[RollDiskRun]:
    """One run per gyroscopic setting of the scenario, in the file's order."""
    return [run_roll_disk(scenario, gyroscopic=g, duration_s=duration_s) for g in scenario.gyroscopic]
