"""Metrics (docs/metrics.md) on synthetic time series with known answers."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acrov_core.experiments import compare
from acrov_core.experiments import metrics as M
from acrov_core.experiments.metrics_table import format_metrics
from acrov_core.experiments.metrics import RunMetrics, compute_metrics, first_level, moving_average, recovery_index
from acrov_core.recording.recorded_row import COLUMNS
from acrov_core.experiments.thesis_data import THESIS_TABLE_8_3
from acrov_core.recording.timeseries import ImpactRecord, TimeSeries
from acrov_core.trajectories import thesis_profile

DT = 0.1
DEG = math.pi / 180


def make_ts(t, depth, ref_depth, pitch=None, ref_pitch=None, f5=None, f6=None, sat5=None, sat6=None,
            impacts=()) -> TimeSeries:
    t = np.asarray(t, dtype=float)
    n = len(t)
    z = np.zeros(n)

    def col(x, default=0.0):
        return np.full(n, default, dtype=float) if x is None else np.asarray(x, dtype=float) * np.ones(n)

    thrust = np.zeros((n, 6))
    thrust[:, 4] = col(f5, 0.6)
    thrust[:, 5] = col(f6, 0.6)
    sat = np.zeros((n, 6), dtype=bool)
    if sat5 is not None:
        sat[:, 4] = sat5
    if sat6 is not None:
        sat[:, 5] = sat6
    scalars = dict.fromkeys(COLUMNS, z)  # zero unless given: a new recorded column needs nothing here
    scalars.update(t_s=t, depth_m=col(depth), pitch_rad=col(pitch), depth_meas_m=col(depth),
                   pitch_meas_rad=col(pitch), ref_depth_m=col(ref_depth), ref_pitch_rad=col(ref_pitch))
    return TimeSeries.from_scalars(list(scalars.values()), thrust_n=thrust, thrust_cmd_n=thrust.copy(), saturated=sat,
                                   impacts=list(impacts))


def thesis_run(duration_s=180.0, depth_error=None, pitch_error=None, **kw) -> TimeSeries:
    """A run that tracks the thesis profile, plus the given error functions of t."""
    t = np.round(np.arange(0.0, duration_s + 1e-9, DT), 10)
    r = thesis_profile().sample(t)
    ez = np.zeros_like(t) if depth_error is None else depth_error(t)
    eth = np.zeros_like(t) if pitch_error is None else pitch_error(t)
    return make_ts(t, r.depth_m + ez, r.depth_m, r.pitch_rad + eth, r.pitch_rad, **kw)


class TestFirstLevel:
    def test_thesis_profile(self):
        t = np.round(np.arange(0, 180.01, DT), 10)
        r = thesis_profile().sample(t)
        z = first_level(r.depth_m)
        assert z is not None and z.reached is not None
        assert (t[z.start], t[z.reached], t[z.next_change]) == (0.0, 15.0, 45.0) and z.level == pytest.approx(0.4)
        p = first_level(r.pitch_rad)
        assert p is not None and p.reached is not None
        assert (t[p.start], t[p.reached], t[p.next_change]) == (20.0, 25.0, 55.0)
        assert p.level == pytest.approx(5 * DEG)

    def test_constant_and_unfinished(self):
        assert first_level(np.full(5, 0.3)) == M.FirstLevel(0, 0, 4, 0.3)
        unfinished = first_level(np.array([0.0, 0.0, 0.1, 0.2, 0.3]))
        assert unfinished is not None
        assert unfinished.start == 1 and unfinished.reached is None
        assert first_level(np.array([])) is None


class TestSettling:
    def test_perfect_tracking_settles_at_the_end_of_the_ramps(self):
        m = compute_metrics(thesis_run())
        assert m.depth.settling_time_s == pytest.approx(15.0)
        assert m.pitch.settling_time_s == pytest.approx(5.0)
        assert m.depth.ss_max_error_m == 0.0 and m.depth.ss_rmse_m == 0.0
        assert m.pitch.ss_max_error_rad == 0.0
        assert m.depth.error_at_15s_m == 0.0
        assert m.surfaced is False

    def test_settling_time_and_steady_state_errors(self):
        # 5 cm late until 30 s, then a constant 1 cm: settles at 30 s; steady state 1 cm.
        m = compute_metrics(thesis_run(depth_error=lambda t: np.where(t < 30.0, -0.05, 0.01)))
        assert m.depth.settling_time_s == pytest.approx(30.0)
        assert m.depth.ss_max_error_m == pytest.approx(0.01)
        assert m.depth.ss_rmse_m == pytest.approx(0.01)
        assert m.depth.error_at_15s_m == pytest.approx(-0.05)

    def test_later_errors_count_in_steady_state_not_in_settling(self):
        # A 3 cm excursion during the 45..60 s ramp (after the next change starts).
        err = lambda t: np.where((t >= 50.0) & (t < 52.0), 0.03, 0.0)  # noqa: E731
        m = compute_metrics(thesis_run(depth_error=err))
        assert m.depth.settling_time_s == pytest.approx(15.0)
        assert m.depth.ss_max_error_m == pytest.approx(0.03)
        n_steady = len(np.arange(15.0, 180.0 + 1e-9, DT))
        assert m.depth.ss_rmse_m == pytest.approx(0.03 * math.sqrt(20 / n_steady), rel=1e-6)

    def test_error_at_the_next_change_means_never(self):
        err = lambda t: np.where((t > 44.0) & (t <= 45.0), 0.05, 0.0)  # noqa: E731
        m = compute_metrics(thesis_run(depth_error=err))
        assert m.depth.settling_time_s is None
        # Never settled: steady state from the moment the reference reaches the level (15 s).
        assert m.depth.ss_max_error_m == pytest.approx(0.05)

    def test_never_settles(self):
        m = compute_metrics(thesis_run(depth_error=lambda t: np.full_like(t, 0.05)))
        assert m.depth.settling_time_s is None
        assert m.depth.ss_max_error_m == pytest.approx(0.05)
        assert m.depth.ss_rmse_m == pytest.approx(0.05)

    def test_pitch_settling_from_the_start_of_its_first_change(self):
        m = compute_metrics(thesis_run(pitch_error=lambda t: np.where(t < 27.0, 2 * DEG, 0.5 * DEG)))
        assert m.pitch.settling_time_s == pytest.approx(7.0)
        assert m.pitch.ss_max_error_rad == pytest.approx(0.5 * DEG)

    def test_band_edges(self):
        # Exactly 2 cm is inside the band.
        m = compute_metrics(thesis_run(depth_error=lambda t: np.full_like(t, 0.02)))
        assert m.depth.settling_time_s == pytest.approx(15.0)

    def test_no_reference_change(self):
        t = np.arange(0, 20, DT)
        depth = 0.5 - 0.1 * np.exp(-t)  # inside 2 cm once 0.1 e^-t <= 0.02
        m = compute_metrics(make_ts(t, depth, 0.5))
        t_in = t[np.argmax(0.1 * np.exp(-t) <= 0.02)]
        assert m.depth.settling_time_s == pytest.approx(t_in)
        assert m.pitch.settling_time_s == 0.0

    def test_run_ending_mid_ramp(self):
        m = compute_metrics(thesis_run(duration_s=10.0))
        assert m.depth.settling_time_s is None
        assert m.depth.ss_max_error_m is None and m.depth.ss_rmse_m is None
        assert m.depth.error_at_15s_m is None
        assert m.input_noise_n is None


class TestForces:
    def test_rms_force_of_the_summed_thrust(self):
        n = len(np.arange(0, 180.01, DT))
        f5 = np.where(np.arange(n) % 2 == 0, 0.9, 0.3)
        m = compute_metrics(thesis_run(f5=f5, f6=0.6))
        assert m.rms_force_n == pytest.approx(math.sqrt(np.mean((f5 + 0.6) ** 2)))
        assert m.rms_force_n == pytest.approx(math.sqrt(0.5 * (1.5 ** 2 + 0.9 ** 2)), rel=1e-3)

    def test_input_noise_after_settling(self):
        t = np.round(np.arange(0, 180.01, DT), 10)
        alternating = 0.6 + 0.2 * np.where(np.arange(len(t)) % 2 == 0, 1.0, -1.0)
        spike = np.where(np.abs(t - 5.0) < 1e-9, 1.5, 0.6)  # before settling: not counted
        m = compute_metrics(thesis_run(f5=spike, f6=alternating))
        # 11 samples in the centred 1 s window: 5 of the sample's sign, 6 of the other.
        assert m.input_noise_n == pytest.approx(0.2 + 0.2 / 11)
        m_smooth = compute_metrics(thesis_run(f5=spike, f6=0.6))
        assert m_smooth.input_noise_n == pytest.approx(0.0, abs=1e-12)

    def test_saturation_fraction(self):
        n = len(np.arange(0, 180.01, DT))
        k = np.arange(n)
        m = compute_metrics(thesis_run(sat5=k % 10 == 0, sat6=k % 4 == 0))
        assert m.saturation_fraction[0] == pytest.approx(np.mean(k % 10 == 0))
        assert m.saturation_fraction[1] == pytest.approx(np.mean(k % 4 == 0))
        assert compute_metrics(thesis_run()).saturation_fraction == (0.0, 0.0)

    def test_moving_average_is_centred(self):
        t = np.arange(0, 5, DT)
        avg = moving_average(t, t.copy())
        np.testing.assert_allclose(avg[5:-5], t[5:-5], atol=1e-12)
        assert avg[0] == pytest.approx(np.mean(t[:6]))


class TestImpacts:
    def test_recovery_and_overshoot(self):
        def err(t):
            e = np.zeros_like(t)
            e[(t >= 30.0) & (t < 33.0)] = 0.08
            return e

        def perr(t):
            return np.where((t >= 30.0) & (t < 31.5), -3 * DEG, 0.0)

        imp = ImpactRecord(t_s=30.0, force_n=2.0, duration_s=0.3)
        m = compute_metrics(thesis_run(depth_error=err, pitch_error=perr, impacts=[imp]))
        (r,) = m.impacts
        assert r.t_s == 30.0 and r.impulse_ns == pytest.approx(0.6)
        assert r.recovery_time_s == pytest.approx(3.0)
        assert r.max_overshoot_m == pytest.approx(0.08)
        assert r.pitch_recovery_time_s == pytest.approx(1.5)
        assert r.pitch_max_overshoot_rad == pytest.approx(3 * DEG)
        # The impact window is excluded from the steady-state errors.
        assert m.depth.ss_max_error_m == 0.0 and m.pitch.ss_max_error_rad == 0.0

    def test_recovery_needs_two_seconds_in_band(self):
        def err(t):
            e = np.zeros_like(t)
            e[(t >= 30.0) & (t < 33.0)] = 0.08
            e[(t >= 34.0) & (t < 35.0)] = 0.03  # back in band for 1 s only, then out again
            return e

        m = compute_metrics(thesis_run(depth_error=err, impacts=[ImpactRecord(30.0, 2.0, 0.3)]))
        assert m.impacts[0].recovery_time_s == pytest.approx(5.0)
        assert m.depth.ss_max_error_m == 0.0

    def test_never_recovers(self):
        err = lambda t: np.where(t >= 150.0, 0.1 + 0.001 * (t - 150.0), 0.0)  # noqa: E731
        m = compute_metrics(thesis_run(depth_error=err, impacts=[ImpactRecord(150.0, 8.0, 0.3)]))
        r = m.impacts[0]
        assert r.recovery_time_s is None
        assert r.max_overshoot_m == pytest.approx(0.13)
        assert m.depth.ss_max_error_m == 0.0  # the window runs to the end of the run

    def test_hold_must_fit_in_the_run(self):
        t = np.arange(0, 10, DT)
        e = np.where(t < 9.0, 0.1, 0.0)
        assert recovery_index(t, e, 0.02, 0) is None
        assert recovery_index(t, np.where(t < 7.0, 0.1, 0.0), 0.02, 0) == 70

    @settings(max_examples=100, deadline=None)
    @given(st.lists(st.sampled_from([0.0, 0.01, 0.02, 0.05, -0.03, math.nan]), min_size=1, max_size=60),
           st.lists(st.floats(0.01, 0.3), min_size=60, max_size=60), st.integers(0, 65), st.floats(0.0, 2.0))
    def test_the_vectorised_recovery_is_the_sample_loop(self, errors, steps, begin, hold_s):
        """The same index as the loop over the samples it replaced (irregular times, NaNs, begin past the end)."""
        t = np.cumsum(steps[:len(errors)])
        e = np.array(errors)

        def loop(t: np.ndarray, error: np.ndarray, band: float, begin: int, hold_s: float) -> int | None:
            n = len(t)
            if begin >= n:
                return None
            inside = np.abs(error) <= band + M._BAND_TOL
            bad = np.flatnonzero(~inside)
            for i in range(begin, n):
                if not inside[i]:
                    continue
                k = np.searchsorted(bad, i)
                if k < bad.size:
                    if t[bad[k]] - t[i] > hold_s + M._TIME_TOL:
                        return i
                elif t[-1] - t[i] >= hold_s - M._TIME_TOL:
                    return i
                else:
                    return None
            return None

        assert recovery_index(t, e, 0.02, begin, hold_s) == loop(t, e, 0.02, begin, hold_s)

    def test_impact_after_the_end(self):
        m = compute_metrics(thesis_run(duration_s=50.0, impacts=[ImpactRecord(75.0, 6.0, 0.3)]))
        r = m.impacts[0]
        assert r.recovery_time_s is None and r.max_overshoot_m is None


class TestSurfaced:
    def test_surfaces_after_reaching_the_first_level(self):
        m = compute_metrics(thesis_run(depth_error=lambda t: np.where((t > 80) & (t < 81), -0.65, 0.0)))
        assert m.surfaced is True

    def test_floating_at_the_start_is_not_surfacing(self):
        # Floats 5 mm above the surface until 10 s, then tracks the reference late.
        def err(t):
            r = thesis_profile().sample(t).depth_m
            return np.where(t < 10.0, -0.005 - r, 0.0)

        m = compute_metrics(thesis_run(depth_error=err))
        assert m.surfaced is False

    def test_never_reaching_the_level(self):
        m = compute_metrics(thesis_run(duration_s=12.0))
        assert m.surfaced is False

    def test_a_plan_that_ends_at_the_surface_is_not_surfacing(self):
        ts = thesis_run()
        ts.ref_depth_m[1500:] = 0.0  # the plan returns to the surface at 150 s ...
        ts.depth_m[1500:] = -0.004  # ... and the vehicle floats there
        assert compute_metrics(ts).surfaced is False
        ts.ref_depth_m[1500:] = 0.3  # the same depths against a deep reference do surface
        assert compute_metrics(ts).surfaced is True


class TestRobustness:
    @pytest.mark.parametrize("n", [0, 1, 2])
    def test_tiny_runs(self, n):
        t = np.arange(n) * DT
        m = compute_metrics(make_ts(t, np.zeros(n), np.zeros(n)))
        json.dumps(m.model_dump(mode="json"), allow_nan=False)
        assert m.saturation_fraction == (0.0, 0.0)

    def test_nans_give_finite_or_null(self):
        ts = thesis_run()
        ts.depth_m[600:620] = np.nan
        ts.thrust_n[700:705, 5] = np.nan
        ts.pitch_rad[:] = np.nan
        m = compute_metrics(ts)
        text = json.dumps(m.model_dump(mode="json"), allow_nan=False)
        assert m.depth.settling_time_s == pytest.approx(15.0)
        assert m.depth.ss_max_error_m == 0.0
        assert m.pitch.settling_time_s is None and m.pitch.ss_max_error_rad is None
        assert m.rms_force_n is not None and math.isfinite(m.rms_force_n)
        assert "NaN" not in text

    def test_json_shape(self):
        m = compute_metrics(thesis_run(impacts=[ImpactRecord(30.0, 2.0, 0.3)]))
        data = m.model_dump(mode="json")
        assert set(data) == {"depth", "pitch", "rms_force_n", "input_noise_n", "saturation_fraction", "surfaced",
                             "impacts"}
        assert set(data["depth"]) == {"settling_time_s", "ss_max_error_m", "ss_rmse_m", "error_at_15s_m"}
        assert set(data["pitch"]) == {"settling_time_s", "ss_max_error_rad", "ss_rmse_rad"}
        assert set(data["impacts"][0]) == {"t_s", "impulse_ns", "recovery_time_s", "max_overshoot_m",
                                           "pitch_recovery_time_s", "pitch_max_overshoot_rad"}
        assert isinstance(data["saturation_fraction"], list) and len(data["saturation_fraction"]) == 2
        assert RunMetrics.model_validate(data) == m


class TestTableAndDocs:
    def test_docs_hold_the_docstring_definitions(self):
        doc = M.__doc__.split("Definitions\n-----------\n", 1)[1].split("\nTimes are in seconds")[0]
        block = " ".join(doc.split("\n", 2)[2].split())
        text = (Path(__file__).resolve().parents[3] / "docs" / "metrics.md").read_text()
        assert block in " ".join(text.split())

    def test_documented_names_stay_importable_from_metrics(self):
        from acrov_core.experiments.metrics import THESIS_TABLE_8_3 as table

        assert table is THESIS_TABLE_8_3
        assert getattr(compare, "THESIS_TABLE_8_3") is THESIS_TABLE_8_3  # not in compare's __all__; acrov compare prints the same table

    def test_thesis_table(self):
        pid = THESIS_TABLE_8_3["nominal"]["pid"]
        assert pid.depth_settling_time_s == 30 and pid.depth_ss_max_error_m == pytest.approx(0.0336)
        assert pid.pitch_ss_rmse_rad == pytest.approx(0.4 * DEG) and pid.input_noise_n == 0.4
        assert THESIS_TABLE_8_3["buoyancy"]["pid"].rms_force_n == 1.61
        assert THESIS_TABLE_8_3["impacts"]["pid"].surfaced is True
        assert THESIS_TABLE_8_3["impacts"]["l1"].depth_max_overshoot_m == pytest.approx(0.12)
        assert THESIS_TABLE_8_3["impacts"]["nasf"].pitch_recovery_s == (4,)
        assert set(THESIS_TABLE_8_3) == {"nominal", "buoyancy", "impacts"}
        assert all(set(v) == {"pid", "nasf", "l1", "l1_ext_pid"} for v in THESIS_TABLE_8_3.values())

    def test_format_side_by_side(self):
        m = compute_metrics(thesis_run(depth_error=lambda t: np.where(t < 30.0, -0.05, 0.01)))
        text = format_metrics(m, thesis=THESIS_TABLE_8_3["nominal"]["pid"])
        lines = text.splitlines()
        assert lines[0].split() == ["sim", "z", "sim", "th", "thesis", "z", "thesis", "th"]
        settling = next(line for line in lines if line.startswith("settling"))
        assert "30.0 s" in settling and "5.0 s" in settling and "30 s" in settling
        assert "1.00 cm" in next(line for line in lines if line.startswith("ss max err"))
        assert "3.36 cm" in next(line for line in lines if line.startswith("ss max err"))
        assert not any(line.startswith("recovery") for line in lines)

    def test_format_impacts(self):
        err = lambda t: np.where((t >= 30.0) & (t < 33.0), 0.08, 0.0)  # noqa: E731
        m = compute_metrics(thesis_run(depth_error=err, impacts=[ImpactRecord(30.0, 2.0, 0.3),
                                                                 ImpactRecord(179.0, 2.0, 0.3)]))
        text = format_metrics({"pid": m}, thesis={"thesis": THESIS_TABLE_8_3["impacts"]["pid"]})
        recovery = next(line for line in text.splitlines() if line.startswith("recovery"))
        assert "3/never s" in recovery and "10/40 s" in recovery
        overshoot = next(line for line in text.splitlines() if line.startswith("max overshoot"))
        assert "8.0 cm" in overshoot and "surfaces" in overshoot
