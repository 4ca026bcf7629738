"""Trajectories: the schema, CSV/JSON files, interpolation, the thesis profile, dam scans, feasibility."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from acrov_core.errors import UserError
from acrov_core.plant.thrusters import ThrusterParams
from acrov_core.trajectories import (
    MAX_POINTS,
    SMOOTHSTEP_PEAK_RATE_FACTOR,
    DamScanParams,
    Interpolation,
    Trajectory,
    TrajectoryError,
    check_feasibility,
    dam_scan,
    envelope,
    load_trajectory,
    thesis_profile,
    trajectory_from_csv,
)
from acrov_core.plant.vehicle import VehicleParams

D5 = math.radians(5.0)


def traj(rows, name="t", interpolation="smoothstep"):
    return Trajectory.model_validate(dict(name=name, interpolation=interpolation,
                      points=[{"t_s": t, "depth_m": z, "pitch_rad": p} for t, z, p in rows]))


def problems_of(data) -> str:
    with pytest.raises(TrajectoryError) as info:
        Trajectory.validated(data)
    return str(info.value)


def pts(*rows):
    return [{"t_s": t, "depth_m": z, "pitch_rad": p} for t, z, p in rows]


# --- schema -------------------------------------------------------------------------------

class TestSchema:
    def test_valid_minimal(self):
        tr = Trajectory.validated({"name": "hold", "points": pts((0, 0.3, 0))})
        assert tr.duration_s == 0.0
        assert tr.interpolation is Interpolation.smoothstep

    @pytest.mark.parametrize("field, index", [("t_s", 1), ("depth_m", 2), ("pitch_rad", 0)])
    @pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
    def test_non_finite_rejected_naming_the_field(self, field, index, bad):
        rows = pts((0, 0, 0), (1, 0.1, 0), (2, 0.2, 0))
        rows[index][field] = bad
        msg = problems_of({"name": "x", "points": rows})
        assert f"points[{index}].{field}" in msg
        assert "finite" in msg

    def test_first_point_must_be_at_zero(self):
        msg = problems_of({"name": "x", "points": pts((1.5, 0, 0), (2, 0, 0))})
        assert "points[0].t_s must be 0" in msg and "1.5" in msg

    @pytest.mark.parametrize("t2", [1.0, 0.5])
    def test_times_strictly_increasing(self, t2):
        msg = problems_of({"name": "x", "points": pts((0, 0, 0), (1, 0, 0), (t2, 0, 0))})
        assert "points[2].t_s" in msg and "strictly increasing" in msg

    def test_many_problems_are_capped(self):
        rows = pts(*[(i, float("nan"), 0) for i in range(50)])
        msg = problems_of({"name": "x", "points": rows})
        assert "points[9].depth_m" in msg and "points[10].depth_m" not in msg
        assert "and 40 more problems" in msg and "after validation" not in msg

    def test_negative_time_rejected(self):
        msg = problems_of({"name": "x", "points": pts((0, 0, 0), (-1, 0, 0))})
        assert "points[1].t_s" in msg

    @pytest.mark.parametrize("pitch", [math.pi / 2 + 1e-6, -2.0])
    def test_pitch_bounded(self, pitch):
        msg = problems_of({"name": "x", "points": pts((0, 0, pitch))})
        assert "points[0].pitch_rad" in msg and "1.57" in msg

    def test_at_least_one_point(self):
        msg = problems_of({"name": "x", "points": []})
        assert msg.startswith("points:") and "at least 1" in msg

    def test_at_most_max_points(self):
        rows = [{"t_s": 0.5 * i, "depth_m": 0.0, "pitch_rad": 0.0} for i in range(MAX_POINTS + 1)]
        msg = problems_of({"name": "x", "points": rows})
        assert msg.startswith("points:") and str(MAX_POINTS) in msg
        rows.pop()
        assert len(Trajectory.validated({"name": "x", "points": rows}).points) == MAX_POINTS

    @pytest.mark.parametrize("name", ["", "   ", "x" * 81, "two\nlines"])
    def test_name_rules(self, name):
        assert "name" in problems_of({"name": name, "points": pts((0, 0, 0))})

    def test_extra_fields_and_unknown_interpolation_rejected(self):
        assert "points[0].speed" in problems_of({"name": "x", "points": [{"t_s": 0, "depth_m": 0, "pitch_rad": 0,
                                                                            "speed": 1}]})
        assert "interpolation" in problems_of({"name": "x", "points": pts((0, 0, 0)), "interpolation": "cubic"})

    def test_error_is_user_error_and_value_error(self):
        with pytest.raises(UserError):
            Trajectory.validated({"name": "x", "points": []})
        with pytest.raises(ValueError):
            Trajectory.validated({"name": "x", "points": []})

    def test_plain_construction_raises_validation_error_with_loc(self):
        with pytest.raises(ValidationError) as info:
            Trajectory(name="x", points=pts((0, 0, 0), (1, float("nan"), 0)))
        assert info.value.errors()[0]["loc"] == ("points", 1, "depth_m")

    def test_json_round_trip(self):
        tr = thesis_profile()
        again = Trajectory.from_json(tr.to_json())
        assert again == tr
        data = json.loads(tr.to_json())
        assert set(data) == {"name", "points", "interpolation"}
        assert set(data["points"][0]) == {"t_s", "depth_m", "pitch_rad"}

    def test_from_json_malformed(self):
        with pytest.raises(TrajectoryError, match="not valid JSON"):
            Trajectory.from_json("{\"name\": ")
        with pytest.raises(TrajectoryError, match=r"points\[1\]\.t_s"):
            Trajectory.from_json(json.dumps({"name": "x", "points": pts((0, 0, 0), (0, 0, 0))}))


# --- CSV ----------------------------------------------------------------------------------

class TestCsv:
    def test_parse(self):
        text = "\ufefft_s,depth_m,pitch_rad\r\n0, 0.0 ,0\r\n\r\n10,0.4,0.05\r\n"
        tr = trajectory_from_csv(text, name="dive")
        assert tr.name == "dive"
        assert [(p.t_s, p.depth_m, p.pitch_rad) for p in tr.points] == [(0, 0, 0), (10, 0.4, 0.05)]

    def test_round_trip_exact(self):
        tr = thesis_profile()
        again = trajectory_from_csv(tr.to_csv(), name=tr.name)
        assert again.points == tr.points
        assert tr.to_csv().splitlines()[0] == "t_s,depth_m,pitch_rad"

    def test_interpolation_option(self):
        tr = trajectory_from_csv("t_s,depth_m,pitch_rad\n0,0,0\n1,1,0\n", name="x", interpolation="pchip")
        assert tr.interpolation is Interpolation.pchip

    @pytest.mark.parametrize("text, needle", [
        ("", "empty file"),
        ("t_s,depth_m,pitch_rad\n", "no points"),
        ("time,depth,pitch\n0,0,0\n", "line 1: the header must be exactly 't_s,depth_m,pitch_rad'"),
        ("t_s,depth_m\n0,0\n", "line 1: the header"),
        ("t_s,depth_m,pitch_rad\n0,0,0\n1,0.1\n", "line 3: expected 3 values"),
        ("t_s,depth_m,pitch_rad\n0,0,0\n1,0.1,0,4\n", "line 3: expected 3 values"),
        ("t_s,depth_m,pitch_rad\n0,0,0\n\n1,abc,0\n", "line 4: depth_m 'abc' is not a number"),
        ("t_s,depth_m,pitch_rad\n0,0,0\n1,nan,0\n", "line 3: depth_m must be a finite number"),
        ("t_s,depth_m,pitch_rad\n0,0,0\n1,0,inf\n", "line 3: pitch_rad must be a finite number"),
        ("t_s,depth_m,pitch_rad\n0,0,0\n2,0,0\n\n2,0,0\n", "line 5: points[2].t_s"),
        ("t_s,depth_m,pitch_rad\n1,0,0\n", "line 2: points[0].t_s must be 0"),
        ("t_s,depth_m,pitch_rad\n0,0,0\n1,0,2.0\n", "line 3 (points[1].pitch_rad)"),
    ])
    def test_malformed(self, text, needle):
        with pytest.raises(TrajectoryError) as info:
            trajectory_from_csv(text, name="x")
        assert needle in str(info.value)

    def test_too_many_rows_stops_early(self):
        text = "t_s,depth_m,pitch_rad\n" + "".join(f"{i},0,0\n" for i in range(MAX_POINTS + 2))
        with pytest.raises(TrajectoryError, match=f"more than {MAX_POINTS} points"):
            trajectory_from_csv(text, name="x")

    def test_load_files(self, tmp_path):
        tr = thesis_profile()
        tr.save(tmp_path / "plan.csv")
        tr.save(tmp_path / "plan.json")
        assert load_trajectory(tmp_path / "plan.csv").name == "plan"
        assert load_trajectory(tmp_path / "plan.csv").points == tr.points
        assert load_trajectory(tmp_path / "plan.json") == tr
        with pytest.raises(TrajectoryError, match="missing.csv: cannot read"):
            load_trajectory(tmp_path / "missing.csv")
        (tmp_path / "bad.csv").write_text("t_s,depth_m,pitch_rad\n0,0,x\n")
        with pytest.raises(TrajectoryError, match=r"bad.csv: line 2: pitch_rad"):
            load_trajectory(tmp_path / "bad.csv")


# --- interpolation ------------------------------------------------------------------------

@st.composite
def point_sets(draw):
    n = draw(st.integers(1, 10))
    dts = draw(st.lists(st.floats(0.05, 40.0), min_size=n - 1, max_size=n - 1))
    t = np.concatenate([[0.0], np.cumsum(dts)]) if n > 1 else np.array([0.0])
    depth = draw(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n))
    pitch = draw(st.lists(st.floats(-1.5, 1.5), min_size=n, max_size=n))
    kind = draw(st.sampled_from(["smoothstep", "pchip"]))
    return traj(list(zip(t.tolist(), depth, pitch)), interpolation=kind)


def dense_times(tr: Trajectory, per_interval: int = 50) -> np.ndarray:
    t = tr.arrays()[0]
    if len(t) == 1:
        return np.array([-1.0, 0.0, 1.0])
    inner = [np.linspace(a, b, per_interval, endpoint=False) for a, b in zip(t[:-1], t[1:])]
    return np.concatenate([[-1.0], *inner, [t[-1], t[-1] + 1.0]])


class TestInterpolation:
    @settings(max_examples=150, deadline=None)
    @given(point_sets())
    def test_never_overshoots(self, tr):
        t_pts, z_pts, th_pts = tr.arrays()
        x = dense_times(tr)
        r = tr.sample(x)
        eps = 1e-12
        for values, pts_values, axis in ((r.depth_m, z_pts, "depth"), (r.pitch_rad, th_pts, "pitch")):
            # Globally within the points' range: a plan of depths >= 0 never goes above the surface.
            assert values.min() >= pts_values.min() - eps and values.max() <= pts_values.max() + eps
            # Monotone between the axis's breakpoints (smoothstep) or between every pair of points (pchip).
            knots = tr.breakpoints_s(axis)
            for a, b in zip(knots[:-1], knots[1:]):
                inside = (x >= a) & (x <= b)
                seg = values[inside]
                va, vb = np.interp([a, b], t_pts, pts_values)
                assert seg.min() >= min(va, vb) - 1e-9 and seg.max() <= max(va, vb) + 1e-9
                d = np.diff(seg)
                assert np.all(d >= -1e-12) or np.all(d <= 1e-12)

    @settings(max_examples=60, deadline=None)
    @given(point_sets(), st.lists(st.floats(-5.0, 400.0), min_size=1, max_size=20))
    def test_scalar_matches_vector(self, tr, times):
        r = tr.sample(np.array(times))
        for k, t in enumerate(times):
            ref = tr.reference(t)
            assert ref.depth_m == pytest.approx(r.depth_m[k], abs=1e-12)
            assert ref.pitch_rad == pytest.approx(r.pitch_rad[k], abs=1e-12)
            assert ref.depth_rate_mps == pytest.approx(r.depth_rate_mps[k], abs=1e-9)
            assert ref.pitch_rate_radps == pytest.approx(r.pitch_rate_radps[k], abs=1e-9)
            assert ref.depth_acc_mps2 == pytest.approx(r.depth_acc_mps2[k], abs=1e-9)
            assert ref.pitch_acc_radps2 == pytest.approx(r.pitch_acc_radps2[k], abs=1e-9)

    @pytest.mark.parametrize("kind", ["smoothstep", "pchip"])
    def test_rates_match_finite_differences(self, kind):
        rows = [(0, 0, 0), (7, 0.3, 0.05), (11, 0.35, -0.02), (20, 0.8, 0.1), (26, 0.1, 0.1), (40, 0.5, -0.08)]
        tr = traj(rows, interpolation=kind)
        h = 1e-3
        x = np.linspace(0.05, 39.95, 3001)
        x = x[np.min(np.abs(x[:, None] - np.array([r[0] for r in rows])[None, :]), axis=1) > 2 * h]
        r, rp, rm = tr.sample(x), tr.sample(x + h), tr.sample(x - h)
        np.testing.assert_allclose(r.depth_rate_mps, (rp.depth_m - rm.depth_m) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(r.pitch_rate_radps, (rp.pitch_rad - rm.pitch_rad) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(r.depth_acc_mps2, (rp.depth_rate_mps - rm.depth_rate_mps) / (2 * h), atol=1e-5)
        np.testing.assert_allclose(r.pitch_acc_radps2, (rp.pitch_rate_radps - rm.pitch_rate_radps) / (2 * h),
                                   atol=1e-5)

    def test_smoothstep_is_c2_with_zero_rate_at_points(self):
        tr = traj([(0, 0, 0), (10, 0.4, 0.05), (15, 0.2, 0.0)])
        for t in (0.0, 10.0, 15.0):
            ref = tr.reference(t)
            assert ref.depth_rate_mps == 0.0 and ref.depth_acc_mps2 == 0.0
            left, right = tr.reference(t - 1e-6), tr.reference(t + 1e-6)
            assert abs(left.depth_acc_mps2) < 1e-4 and abs(right.depth_acc_mps2) < 1e-4
        assert tr.reference(10.0).depth_m == 0.4

    def test_smoothstep_peak_rate(self):
        tr = traj([(0, 0, 0), (15, 0.4, 0)])
        r = tr.sample(np.linspace(0, 15, 3001))
        assert r.depth_rate_mps.max() == pytest.approx(SMOOTHSTEP_PEAK_RATE_FACTOR * 0.4 / 15, rel=1e-6)
        assert tr.reference(7.5).depth_m == pytest.approx(0.2)

    def test_collinear_points_make_one_ramp(self):
        one = traj([(0, 0, 0), (15, 0.4, 0), (30, 0.4, 0)])
        three = traj([(0, 0, 0), (5, 0.4 / 3, 0), (10, 0.8 / 3, 0), (15, 0.4, 0), (30, 0.4, 0)])
        x = np.linspace(0, 30, 601)
        np.testing.assert_allclose(three.sample(x).depth_m, one.sample(x).depth_m, atol=1e-12)
        assert three.breakpoints_s("depth") == [0.0, 15.0, 30.0]
        # A kink is kept: the ramp stops at 10 s.
        kinked = traj([(0, 0, 0), (10, 0.3, 0), (15, 0.4, 0)])
        assert kinked.breakpoints_s("depth") == [0.0, 10.0, 15.0]

    def test_dense_curve_is_not_merged_into_one_line(self):
        # Each point is within the tolerance of its neighbours' chord, yet the cone method
        # keeps the curve: no straight piece strays more than the tolerance from the points.
        t = np.linspace(0, 60, 601)
        z = 0.3 + 0.2 * np.sin(2 * np.pi * t / 60)
        tr = traj(list(zip(t, z, np.zeros_like(t))))
        knots = tr.breakpoints_s("depth")
        assert len(knots) > 40
        assert np.max(np.abs(np.interp(t, knots, np.interp(knots, t, z)) - z)) <= 1e-4 + 1e-12
        # pchip is the interpolation for such dense sets: it passes through every point.
        dense = traj(list(zip(t, z, np.zeros_like(t))), interpolation="pchip")
        assert np.max(np.abs(dense.sample(t).depth_m - z)) < 1e-12

    def test_pchip_passes_through_points_and_holds(self):
        rows: list[tuple[float, float, float]] = [(0, 0, 0), (1, 0.1, 0), (2, 0.15, 0), (3, 0.4, 0.1)]
        tr = traj(rows, interpolation="pchip")
        for t, z, p in rows:
            assert tr.reference(t).depth_m == pytest.approx(z)
        for t in (-1.0, 0.0, 3.0, 10.0):
            ref = tr.reference(t)
            assert ref.depth_rate_mps == 0.0 and ref.pitch_rate_radps == 0.0
        assert tr.reference(10.0).depth_m == 0.4 and tr.reference(-1).depth_m == 0.0

    @pytest.mark.parametrize("kind", ["smoothstep", "pchip"])
    def test_single_point_is_a_hold(self, kind):
        tr = traj([(0, 0.3, 0.02)], interpolation=kind)
        for t in (-1.0, 0.0, 5.0):
            ref = tr.reference(t)
            assert (ref.depth_m, ref.pitch_rad, ref.depth_rate_mps, ref.depth_acc_mps2) == (0.3, 0.02, 0.0, 0.0)
        assert np.all(tr.sample([0.0, 3.0]).depth_m == 0.3)


# --- thesis profile -------------------------------------------------------------------------

class TestThesisProfile:
    @pytest.mark.parametrize("t, depth, pitch_deg", [
        (0.0, 0.0, 0.0), (7.5, 0.2, 0.0), (15.0, 0.4, 0.0), (20.0, 0.4, 0.0), (22.5, 0.4, 2.5), (25.0, 0.4, 5.0),
        (45.0, 0.4, 5.0), (52.5, 0.5, 5.0), (57.5, None, 2.5), (60.0, 0.6, 0.0), (100.0, 0.6, 0.0),
        (107.5, 0.55, -2.5), (115.0, 0.5, -5.0), (180.0, 0.5, -5.0), (500.0, 0.5, -5.0),
    ])
    def test_values(self, t, depth, pitch_deg):
        ref = thesis_profile().reference(t)
        if depth is not None:
            assert ref.depth_m == pytest.approx(depth, abs=1e-12)
        assert math.degrees(ref.pitch_rad) == pytest.approx(pitch_deg, abs=1e-9)

    def test_each_ramp_is_one_smoothed_ramp(self):
        tr = thesis_profile()
        assert tr.duration_s == 180.0
        assert tr.breakpoints_s("depth") == [0.0, 15.0, 45.0, 60.0, 100.0, 115.0, 180.0]
        assert tr.breakpoints_s("pitch") == [0.0, 20.0, 25.0, 55.0, 60.0, 100.0, 115.0, 180.0]
        # The depth ramp is not stopped at 55 s, where only pitch starts to change.
        assert tr.reference(55.0).depth_rate_mps > 0.015
        assert tr.reference(7.5).depth_rate_mps == pytest.approx(0.05)
        assert tr.reference(52.5).depth_rate_mps == pytest.approx(0.025)

    def test_never_above_the_surface(self):
        r = thesis_profile().sample(np.arange(0, 180, 0.01))
        assert r.depth_m.min() >= 0.0
        assert np.abs(r.pitch_rad).max() <= D5 + 1e-12


# --- dam scan -------------------------------------------------------------------------------

class TestDamScan:
    def test_levels_dwell_and_return(self):
        p = DamScanParams(top_m=0.2, bottom_m=0.65, step_m=0.1, speed_mps=0.05, dwell_s=8, pitch_rad=0.05)
        assert p.levels_m() == [0.2, 0.3, 0.4, 0.5, 0.6, 0.65]
        tr = dam_scan(p)
        pts_ = tr.points
        holds = [(a, b) for a, b in zip(pts_[:-1], pts_[1:]) if a.depth_m == b.depth_m]
        assert [a.depth_m for a, _ in holds] == p.levels_m()
        assert all(b.t_s - a.t_s == pytest.approx(8.0) for a, b in holds)
        assert pts_[-1].depth_m == 0.0 and pts_[-1].pitch_rad == 0.0
        assert max(q.depth_m for q in pts_) == 0.65
        r = tr.sample(np.arange(0, tr.duration_s, 0.01))
        assert r.depth_rate_mps.max() == pytest.approx(0.05, rel=1e-3)
        assert -r.depth_rate_mps.min() == pytest.approx(0.05, rel=1e-3)
        assert r.depth_m.min() >= 0.0 and r.depth_m.max() <= 0.65
        # Pitch is held at the scan pitch through every level.
        mid = tr.reference(holds[2][0].t_s + 4.0)
        assert mid.pitch_rad == pytest.approx(0.05) and mid.depth_m == pytest.approx(0.4)

    def test_without_return_ends_at_bottom(self):
        tr = dam_scan(DamScanParams(top_m=0.3, bottom_m=0.5, step_m=0.1, return_to_surface=False))
        assert tr.points[-1].depth_m == 0.5
        assert tr.points[-1].t_s - tr.points[-2].t_s == pytest.approx(10.0)

    def test_exact_multiple_has_no_sliver_step(self):
        p = DamScanParams(top_m=0.1, bottom_m=0.7, step_m=0.2)
        assert p.levels_m() == [0.1, 0.3, 0.5, 0.7]

    def test_default_scan_is_feasible(self):
        f = check_feasibility(dam_scan())
        assert f.ok, f.errors

    @pytest.mark.parametrize("changes, needle", [
        ({"top_m": 0.5, "bottom_m": 0.5}, "shallower"),
        ({"top_m": 0.6, "bottom_m": 0.5}, "shallower"),
        ({"step_m": 0.0}, "step_m"),
        ({"speed_mps": -0.1}, "speed_mps"),
        ({"dwell_s": -1.0}, "dwell_s"),
        ({"top_m": float("nan")}, "top_m"),
        ({"step_m": 1e-6}, "levels"),
    ])
    def test_invalid(self, changes, needle):
        with pytest.raises(ValidationError, match=needle):
            DamScanParams(**changes)


# --- feasibility ----------------------------------------------------------------------------

class TestFeasibility:
    def test_envelope_numbers(self):
        env = envelope(VehicleParams(), ThrusterParams())
        assert env.max_descent_rate_mps == pytest.approx((2 * 1.1 - 1.2) / 12.0)  # 8.3 cm/s
        assert env.max_ascent_rate_mps == pytest.approx((2 * 1.1 + 1.2) / 12.0)
        assert math.degrees(env.max_pitch_rad) == pytest.approx(math.degrees(math.asin(0.1)))  # 5.74 deg
        assert env.hold_thrust_n == pytest.approx(0.6)
        assert env.depth_max_m == pytest.approx(1.2 - 0.152)

    def test_too_fast_descent_is_refused_with_the_limit(self):
        f = check_feasibility(traj([(0, 0, 0), (5, 0.6, 0)]))
        assert not f.ok
        msg = f.errors[0]
        assert "limit 1.10 N" in msg and "descent rate" in msg and "0.083 m/s" in msg and "W-B = -1.2 N" in msg
        assert f.peak_thrust_n[1] > 1.1

    def test_too_fast_ascent_is_refused(self):
        f = check_feasibility(traj([(0, 0.9, 0), (2, 0.1, 0)]))
        assert not f.ok and "ascent rate" in f.errors[0] and "0.283 m/s" in f.errors[0]

    def test_pitch_beyond_envelope_is_refused(self):
        f = check_feasibility(traj([(0, 0, 0), (30, 0.5, math.radians(7))]))
        assert not f.ok
        assert any("pitch +7.0 deg exceeds the 5.7 deg" in e for e in f.errors)

    def test_depth_limits(self):
        f = check_feasibility(traj([(0, 0, 0), (60, 1.1, 0)]))
        assert not f.ok and "points[1].depth_m = 1.1 m" in f.errors[0] and "1.048" in f.errors[0]
        f = check_feasibility(traj([(0, -0.1, 0), (60, 0.5, 0)]))
        assert not f.ok and "points[0].depth_m" in f.errors[0]
        assert check_feasibility(traj([(0, 0, 0), (60, 1.1, 0)]), depth_max_m=1.5).ok

    def test_near_limit_warns(self):
        # Peak rate 0.06 m/s: F = (12 * 0.06 + 1.2) / 2 = 0.96 N, 87 % of 1.1 N.
        tr = traj([(0, 0, 0), (SMOOTHSTEP_PEAK_RATE_FACTOR * 0.6 / 0.06, 0.6, 0)])
        f = check_feasibility(tr)
        assert f.ok and f.warnings and "% of its 1.10 N limit" in f.warnings[0]
        assert check_feasibility(tr, warn_fraction=0.95).warnings == []

    def test_cannot_hold_depth(self):
        f = check_feasibility(traj([(0, 0.3, 0)]), vehicle=VehicleParams(floatability_n=-2.4))
        assert not f.ok and "cannot hold any depth" in f.errors[0]

    def test_thesis_profile_is_feasible_with_warnings(self):
        f = check_feasibility(thesis_profile())
        assert f.ok, f.errors
        # Diving 0.025 m/s at +5 deg (45..55 s) needs 1.19 N on the rear thruster 6, the
        # thesis' own saturation (ch. 8.3); holding -5 deg needs 1.04 N on thruster 5.
        assert f.peak_thrust_n[1] == pytest.approx(0.6 + 0.15 + 0.5 * 0.6 * math.sin(D5) / 0.06, abs=2e-3)
        assert 50.0 < f.peak_thrust_t_s[1] < 55.0
        assert f.peak_thrust_n[0] == pytest.approx(0.6 + 0.5 * 0.6 * math.sin(D5) / 0.06, abs=2e-3)
        assert any("thruster 6" in w and "saturate" in w for w in f.warnings)
        assert any("thruster 5" in w and "94 %" in w for w in f.warnings)

    def test_larger_lever_arm_removes_the_saturation(self):
        f = check_feasibility(thesis_profile(), thrusters=ThrusterParams(l1_m=0.09))
        assert f.ok and not any("saturate" in w for w in f.warnings)

    def test_long_plan_is_checked_in_chunks(self):
        t = np.arange(0, 30_000, 1.0)
        tr = traj(list(zip(t, 0.3 + 0.05 * np.sin(t / 500), np.zeros_like(t))))
        f = check_feasibility(tr)
        assert f.ok and f.peak_thrust_n[0] == pytest.approx(0.6, abs=0.01)


def test_json_schema_is_the_documented_one():
    schema = Trajectory.model_json_schema()
    assert set(schema["properties"]) == {"name", "points", "interpolation"}
    point = schema["$defs"]["TrajectoryPoint"]
    assert set(point["properties"]) == {"t_s", "depth_m", "pitch_rad"}
    assert point["additionalProperties"] is False
