"""The heave-pitch polygon of a geometry (issue 30): the AC-ROV's diamond, the BlueROV2's exact reach."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from acrov_core.experiments.plant_files import load_plant
from acrov_core.plant.heave_pitch_reach import HeavePitchReach
from acrov_core.plant.thruster_geometry import geometry_matrix


def test_the_acrovs_polygon_is_its_pairs_diamond():
    t = load_plant("pool").thrusters
    pair, reach = t.vertical_pair(), HeavePitchReach(t.geometry_units)
    rng = np.random.default_rng(30)
    tau_z, tau_th = rng.uniform(-3, 3, 200), rng.uniform(-0.2, 0.2, 200)
    f5, f6 = pair.split(tau_z, tau_th)
    np.testing.assert_allclose(reach.load(tau_z, tau_th), np.maximum(abs(f5), abs(f6)) / t.limit_n, rtol=1e-9)
    assert reach.heave_range_n(0.03) == pytest.approx((-pair.heave_room_n(0.03), pair.heave_room_n(0.03)))


def test_the_bluerov2s_polygon_is_what_its_eight_thrusters_give():
    """A wrench is inside (load <= 1) exactly when thrusts within the T200s' limits give it, roll and the pilot's
    axes at 0 (a linear programme each); the heave reaches 4 x 51.485 N down and 4 x 39.913 N up."""
    t = load_plant("bluerov2-heavy").thrusters
    units = t.units or ()
    reach = HeavePitchReach(units)
    assert reach.heave_range_n(0.0) == pytest.approx((-4 * 39.913, 4 * 51.485))
    b = geometry_matrix(units)
    rows = [0, 1, 2, 3, 4, 5]
    bounds = [(u.reverse_n, u.forward_n) for u in units]
    rng = np.random.default_rng(30)
    for tau_z, tau_th in zip(rng.uniform(-250, 250, 40), rng.uniform(-25, 25, 40)):
        load = float(reach.load(tau_z, tau_th))
        if abs(load - 1.0) < 1e-6:
            continue
        tau = np.array([0.0, 0.0, tau_z, 0.0, tau_th, 0.0])
        res = linprog(np.zeros(8), A_eq=b[rows], b_eq=tau, bounds=bounds, method="highs")
        assert (res.status == 0) == (load < 1.0), (tau_z, tau_th, load)


def test_the_depth_first_fit_is_the_pairs_on_the_acrov_and_uses_the_t200s_forward_thrust():
    t = load_plant("pool").thrusters
    pair, reach = t.vertical_pair(), HeavePitchReach(t.geometry_units)
    rng = np.random.default_rng(3)
    for tau_z, tau_th, reserve in zip(rng.uniform(-4, 4, 100), rng.uniform(-0.3, 0.3, 100), rng.uniform(0, 0.1, 100)):
        a, b = pair.fit_depth_first(tau_z, tau_th, reserve), reach.fit_depth_first(tau_z, tau_th, reserve)
        assert (b.tau_z_n, b.tau_theta_nm) == pytest.approx((a.tau_z_n, a.tau_theta_nm), abs=1e-12)
        # Cut = moved by more than round-off (the pair's room limit - (limit - kept) may miss kept by 1 ulp).
        assert b.heave_limited == (abs(a.tau_z_n - tau_z) > 1e-12)
        assert b.pitch_limited == (abs(a.tau_theta_nm - tau_th) > 1e-12)
    blue = HeavePitchReach(load_plant("bluerov2-heavy").thrusters.units or ())
    down, up = blue.fit_depth_first(200.0, 0.0), blue.fit_depth_first(-200.0, 5.0)
    assert down == (200.0, 0.0, False, False)  # the pair's 160 N would have cut it
    assert up.tau_z_n == pytest.approx(-159.652) and up.heave_limited and abs(up.tau_theta_nm) < 1e-9 and up.pitch_limited
