"""ArduSub's MANUAL path (channels, vectored-6DOF mix, PWM) and its inverse, against the plant's geometry."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from acrov_core.experiments.scenarios import load_scenario
from acrov_core.plant import ardusub_mixer as mx
from acrov_core.plant.thruster_geometry import ThrustCurve, ThrusterUnit, geometry_matrix


@pytest.fixture(scope="module")
def units() -> tuple[ThrusterUnit, ...]:
    from acrov_server.web.runtime import sim_config

    return sim_config(load_scenario("bluerov2-nominal"), None).thrusters.geometry_units


def _curve(unit: ThrusterUnit) -> ThrustCurve:
    assert unit.curve is not None
    return unit.curve


def test_norm_input_is_rc_channels_around_the_trim() -> None:
    assert [mx.norm_input(p) for p in (1100, 1300, 1500, 1700, 1900)] == [-1.0, -0.5, 0.0, 0.5, 1.0]
    assert mx.norm_input(2100) == 1.0 and mx.norm_input(900) == -1.0
    asymmetric = mx.ChannelRange(1000, 1500, 1900)
    assert mx.norm_input(1250, asymmetric) == -0.5 and mx.norm_input(1700, asymmetric) == 0.5


def test_thrust_to_pwm_truncates_as_the_int16_conversion() -> None:
    assert mx.thrust_to_pwm(0.0) == 1500 and mx.thrust_to_pwm(1.0) == 1900 and mx.thrust_to_pwm(-1.0) == 1100
    # The sum 1500 + u x 400 is converted whole: 1500.996 -> 1500, 1499.004 -> 1499.
    assert mx.thrust_to_pwm(0.00249) == 1500 and mx.thrust_to_pwm(-0.00249) == 1499
    assert mx.thrust_to_pwm(0.5, pwm_min_us=1000, pwm_max_us=2000) == 1750


def test_joystick_scaling_at_the_default_gain() -> None:
    # JS_GAIN_DEFAULT 0.5: full stick is 1500 +- 200 us; the throttle's 0..1000 is 1300..1700.
    assert mx.manual_control_to_channels(1000, -1000, 1000, 500) == (1500, 1500, 1700, 1600, 1700, 1300)
    assert mx.manual_control_to_channels(0, 0, 500, 0) == (1500,) * 6
    assert mx.manual_control_to_channels(0, 0, 0, 0, gain=1.0) == (1500, 1500, 1100, 1500, 1500, 1500)


def test_each_input_drives_the_motors_its_factors_name() -> None:
    throttle = mx.mix_vectored_6dof(mx.PilotInputs(throttle=0.5))
    assert throttle.tolist() == [0, 0, 0, 0, -0.5, -0.5, -0.5, -0.5]
    forward = mx.mix_vectored_6dof(mx.PilotInputs(forward=0.5))
    assert forward.tolist() == [-0.5, -0.5, 0.5, 0.5, 0, 0, 0, 0]


def test_a_saturated_group_is_normalised_by_its_largest_motor() -> None:
    out = mx.mix_vectored_6dof(mx.PilotInputs(roll=1.0, pitch=1.0, throttle=1.0))
    # rpt of M5..M8: -1, -3, 1, -1 -> divided by 3
    assert out[4:].tolist() == pytest.approx([-1 / 3, -1.0, 1 / 3, -1 / 3])


def test_the_mix_pushes_as_the_plant_geometry_says(units: tuple[ThrusterUnit, ...]) -> None:
    """Positive pilot inputs give the wrench of ArduSub's convention through our geometry matrix."""
    b = geometry_matrix(units)
    curve = [_curve(u) for u in units]

    def wrench(inputs: mx.PilotInputs) -> np.ndarray:
        out = mx.mix_vectored_6dof(inputs)
        return b @ np.array([c.force(o) for c, o in zip(curve, out)])

    # rows: surge, sway, heave (down +), roll, pitch, yaw
    assert wrench(mx.PilotInputs(forward=0.3))[0] > 0
    assert wrench(mx.PilotInputs(lateral=0.3))[1] > 0
    assert wrench(mx.PilotInputs(throttle=0.3))[2] < 0  # throttle up: the vehicle rises
    assert wrench(mx.PilotInputs(roll=0.3))[3] > 0
    assert wrench(mx.PilotInputs(pitch=0.3))[4] > 0
    assert wrench(mx.PilotInputs(yaw=0.3))[5] > 0


@pytest.mark.parametrize("inputs", list(itertools.product((-0.4, 0.0, 0.25), repeat=3)))
def test_the_inverse_gives_back_channels_of_outputs_in_the_mix_span(inputs: tuple[float, ...]) -> None:
    roll, pitch, forward = inputs
    wanted = mx.PilotInputs(roll=roll, pitch=pitch, yaw=0.1, throttle=-0.2, forward=forward, lateral=0.05)
    outputs = mx.mix_vectored_6dof(wanted)
    channels = mx.channels_for_outputs(outputs)
    back = mx.outputs_for_channels(channels)
    # A channel is whole microseconds: each motor within 3 x 1/800 of a quantum plus the PWM truncation.
    assert np.max(np.abs(back - outputs)) <= 3 * 0.5 / 400 + 1 / 400


def test_the_inverse_of_a_pure_twist_is_neutral() -> None:
    # The four verticals pushing +, -, -, + make no roll, pitch or heave: nothing ArduSub's inputs can ask.
    twist = [0, 0, 0, 0, 0.3, -0.3, -0.3, 0.3]
    assert mx.channels_for_outputs(twist) == (1500,) * 6


def test_yaw_is_scaled_by_acro_yaw_p() -> None:
    channels = mx.channels_for_outputs([0.2, -0.2, -0.2, 0.2, 0, 0, 0, 0], acro_yaw_p=9.0)
    assert channels[3] == 1540  # half the channel for twice the gain
    assert mx.inputs_from_channels(channels, acro_yaw_p=9.0).yaw == pytest.approx(0.2)


def test_output_for_thrust_is_neutral_for_no_force_and_inverts_each_branch(units: tuple[ThrusterUnit, ...]) -> None:
    curve = _curve(units[0])
    assert mx.output_for_thrust(curve, 0.0) == 0.0 and mx.output_for_thrust(curve, 1e-9) == 0.0
    for force in (-39.0, -10.0, -0.5, 0.5, 10.0, 51.0):
        assert curve.force(mx.output_for_thrust(curve, force)) == pytest.approx(force, abs=1e-9)
    assert mx.output_for_thrust(curve, 80.0) == 1.0 and mx.output_for_thrust(curve, -80.0) == -1.0
