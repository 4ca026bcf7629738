"""The roll-disk vehicle's dynamics: angular momentum, motor limits, the disturbance torques' structure."""

import math

import numpy as np
import pytest

from acrov_core.roll_disk.config import DISK, RollDiskParams, rotors, stall_torque_for
from acrov_core.roll_disk.controller import AttitudeReference, RollDiskControl, RollDiskController
from acrov_core.roll_disk.dynamics import (
    RollDiskPlant,
    counter_torque,
    load_torque,
    motor_torque_limit,
    thrust_wrench,
)
from acrov_core.plant.vehicle import VehicleParams


def _free_vehicle(*, gyroscopic: bool) -> RollDiskParams:
    """No water and no gravity: no damping, no righting moment, no thrust, no load torque."""
    hull = VehicleParams(floatability_n=0.0, righting_moment_nm=0.0, coriolis=True, damping_surge_nspm=0.0,
                         damping_sway_nspm=0.0, damping_heave_nspm=0.0, damping_roll_nmsprad=0.0,
                         damping_pitch_nmsprad=0.0, damping_yaw_nmsprad=0.0)
    return RollDiskParams(hull=hull, thrust_coefficient_ns2prad2=1e-30, load_coefficient_nms2prad2=1e-30,
                          gyroscopic=gyroscopic, disk_inertia_kgm2=5.1e-5)


def _spin(plant: RollDiskPlant, seconds: float) -> None:
    for k in range(int(seconds / 0.005)):
        t = k * 0.005
        # every motor driven, each its own way: internal torques only
        torques = [0.004 * math.sin(1.3 * t + i) for i in range(4)] + [0.01 * math.cos(0.7 * t)]
        plant.advance(torques, 0.005)


def test_angular_momentum_of_hull_and_rotors_is_conserved_without_external_torques():
    plant = RollDiskPlant(_free_vehicle(gyroscopic=True))
    plant.state[9:12] = [0.3, -0.2, 0.5]
    h0 = np.array(plant.angular_momentum())
    _spin(plant, 5.0)
    assert max(abs(w) for w in plant.speeds_radps) > 100  # the rotors did spin
    h1 = np.array(plant.angular_momentum())
    assert np.linalg.norm(h1 - h0) < 1e-6 * np.linalg.norm(h0)


def test_without_the_gyroscopic_torques_it_is_not_conserved():
    plant = RollDiskPlant(_free_vehicle(gyroscopic=False))
    plant.state[9:12] = [0.3, -0.2, 0.5]
    h0 = np.array(plant.angular_momentum())
    _spin(plant, 5.0)
    assert np.linalg.norm(np.array(plant.angular_momentum()) - h0) > 1e-3 * np.linalg.norm(h0)


def test_the_disk_motor_never_exceeds_its_1500_rad_s():
    params = RollDiskParams(disk_inertia_kgm2=3.52e-5)
    plant = RollDiskPlant(params)
    top = 0.0
    for _ in range(int(40.0 / 0.01)):
        plant.advance([0.0] * 4 + [10.0], 0.01)  # far beyond the stall torque
        top = max(top, plant.disk_speed_radps)
    assert top <= 1500.0
    assert top > 1400.0  # it gets near: drag is all that holds it below
    assert plant.torques_nm[DISK] == pytest.approx(motor_torque_limit(plant.disk_speed_radps, 1.0, params), rel=0.05)


def test_torque_speed_line():
    p = RollDiskParams()
    tau_s = p.motor_stall_torque_nm
    assert motor_torque_limit(0.0, 1.0, p) == tau_s
    assert motor_torque_limit(750.0, 1.0, p) == pytest.approx(tau_s / 2)
    assert motor_torque_limit(1500.0, 1.0, p) == 0.0
    assert motor_torque_limit(750.0, -1.0, p) == tau_s  # braking: the current limit


def test_stall_torque_gives_the_ac_rov_thrust_limit_at_full_torque():
    p = RollDiskParams()
    assert p.motor_stall_torque_nm == pytest.approx(
        stall_torque_for(1.1, thrust_coefficient=1.2e-5, load_coefficient=9.25e-8, gear_ratio=1.0,
                         no_load_speed_radps=1500.0))
    plant = RollDiskPlant(p)
    for _ in range(int(3.0 / 0.005)):
        plant.advance([1.0, 0.0, 0.0, 0.0, 0.0], 0.005)
    assert plant.thrusts_n[0] == pytest.approx(1.1, rel=1e-3)


def test_pushing_differentially_adds_the_load_torques_pushing_together_cancels_them():
    p = RollDiskParams()
    rots = rotors(p)
    yaw = load_torque(rots, p, [0.5, -0.5, 0.0, 0.0, 0.0])
    surge = load_torque(rots, p, [0.5, 0.5, 0.0, 0.0, 0.0])
    pitch = load_torque(rots, p, [0.0, 0.0, -0.5, 0.5, 0.0])
    k = p.load_coefficient_nms2prad2 / p.thrust_coefficient_ns2prad2
    c = math.cos(math.pi / 4)
    assert yaw == pytest.approx((-k * c, -k * c, 0.0))  # Q = [c (Q1 - Q2), s (Q1 - Q2), ...]: roll and pitch
    assert surge == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
    assert pitch == pytest.approx((0.0, 0.0, k), abs=1e-15)  # -Q3 - Q4: yaw
    w = thrust_wrench(rots, [0.5, -0.5, -0.5, 0.5, 0.0])
    assert w == pytest.approx((0.0, 0.0, 0.0, 0.0, p.pitch_lever_m, p.yaw_lever_m))


def test_the_disk_counter_torque_acts_on_roll_and_pitch_at_45_deg():
    p = RollDiskParams()
    rots = rotors(p)
    ct = counter_torque(rots, [0.0, 0.0, 0.0, 0.0, 100.0])
    c = math.cos(math.pi / 4)
    jm, jd = p.rotor_inertia_kgm2, p.disk_inertia_kgm2
    # A.4.2: cos(pi/4)(-J_disk + J_m) w_dot on roll (the sign of -H w_dot); its pitch twin
    assert ct == pytest.approx((c * (jd - jm) * 100.0, -c * (jd + jm) * 100.0, 0.0))


def test_roll_compensation_cancels_the_predicted_roll_of_the_thrusters():
    p = RollDiskParams()
    ctl = RollDiskController(p, RollDiskControl(roll_compensation=True))
    speeds = [120.0, -120.0, 30.0, -30.0, 200.0]
    # on its reference, turning at 0.2 rad/s: the yaw pair holds the damping's 0.036 N m
    decision = ctl.step((0.0, 0.0, 0.3), (0.0, 0.0, 0.2), speeds, AttitudeReference(0.0, 0.0, 0.0, 0.3, 0.2, 0.0))
    d = ctl._thruster_disturbance(decision.torques_nm[:4], speeds)
    disk = rotors(p)[DISK]
    y = disk.yoerger
    accel = (decision.torques_nm[DISK] - y.shaft_damping_nms2prad2 * 200.0 ** 2) / y.shaft_inertia_kgm2
    assert not decision.disk_saturated
    assert abs(d[0]) > 1e-4  # there was roll to cancel
    assert d[0] + counter_torque((disk,), (accel,))[0] == pytest.approx(0.0, abs=1e-12)
