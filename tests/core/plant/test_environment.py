"""Impacts with a point of application (lever arm) and a duration: the moment r x F and the pitch response."""

import math

from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from acrov_core.plant.environment import EventSchedule, Impact
from acrov_core.closed_loop.simulation import Plant, SimConfig
from acrov_core.plant.thrusters import ThrusterParams
from acrov_core.plant.vehicle import VehicleParams

IDEAL = ThrusterParams(dead_zone_n=0.0, hysteresis_n=0.0, time_constant_s=0.0)


def test_default_impact_has_no_moment_and_the_schedule_no_point_load():
    impact = Impact(t_s=1.0, force_n=2.0)
    assert impact.lever_arm_m == (0.0, 0.0, 0.0) and not impact.has_moment and impact.duration_s == 0.3
    schedule = EventSchedule([impact])
    assert schedule.load(1.1) == ((0.0, 0.0, 2.0), ())
    assert schedule.force(1.1) == (0.0, 0.0, 2.0) and schedule.force(1.3) == (0.0, 0.0, 0.0)


def test_off_centre_impact_gives_its_point_load_while_active():
    arm = (0.06, 0.0, -0.076)
    schedule = EventSchedule([Impact(t_s=1.0, force_n=4.0, duration_s=0.5, lever_arm_m=arm)])
    assert schedule.load(0.9) == ((0.0, 0.0, 0.0), ())
    assert schedule.load(1.4) == ((0.0, 0.0, 4.0), (((0.0, 0.0, 4.0), arm),))
    assert schedule.load(1.5) == ((0.0, 0.0, 0.0), ())  # duration 0.5 s: over


def test_push_on_the_bow_pitches_the_nose_down_as_the_one_dof_model():
    """A downward push F at x = +a for T: I q_dot = -a F cos(theta) - D q - W zG sin(theta), the exact pitch ODE
    of a fully immersed neutral hull (heave and pitch do not couple there)."""
    force, arm, duration = 2.0, 0.06, 0.3
    vehicle = VehicleParams(floatability_n=0.0)
    impact = Impact(t_s=0.0, force_n=force, duration_s=duration, lever_arm_m=(arm, 0.0, 0.0))
    plant = Plant(SimConfig(vehicle=vehicle, thrusters=IDEAL), events=EventSchedule([impact]), initial_depth_m=0.4)
    inertia, d, wzg = vehicle.inertia_kgm2[1], vehicle.damping_pitch_nmsprad, vehicle.righting_moment_nm

    def pitch(t, y):
        push = -arm * force * math.cos(y[0]) if t < duration else 0.0
        return [y[1], (push - d * y[1] - wzg * math.sin(y[0])) / inertia]

    seen = []
    for t in (0.3, 1.0):
        plant.advance(t - plant.t_s, [0.0] * 6)
        ref = solve_ivp(pitch, (0.0, t), [0.0, 0.0], rtol=1e-11, atol=1e-13, max_step=0.01)
        assert_allclose(plant.truth().pitch_rad, ref.y[0, -1], rtol=1e-5)
        seen.append(plant.truth().pitch_rad)
    assert seen[0] < -math.radians(2.0)  # nose down, a few degrees at the end of the push
    central = Plant(SimConfig(vehicle=vehicle, thrusters=IDEAL), initial_depth_m=0.4,
                    events=EventSchedule([impact.model_copy(update={"lever_arm_m": (0.0, 0.0, 0.0)})]))
    central.advance(1.0, [0.0] * 6)
    assert central.truth().pitch_rad == 0.0
