"""One schema for the recorded row: the simulation's recorder, TimeSeries and its CSV all read it."""

from dataclasses import fields
from typing import Any

import numpy as np
import pytest

from acrov_core.recording.recorded_row import COLUMNS, THRUSTER_COLUMNS, RecordedRow, row_from
from acrov_core.closed_loop.simulation import Simulation
from acrov_core.recording.timeseries import TimeSeries

#: The header recordings have had since the start (a new column goes after them: files stay comparable).
HISTORICAL_COLUMNS = (
    "t_s", "depth_m", "pitch_rad", "roll_rad", "yaw_rad", "x_m", "y_m", "depth_meas_m", "pitch_meas_rad",
    "depth_rate_est_mps", "ref_depth_m", "ref_pitch_rad", "tau_z_n", "tau_theta_nm",
)


@pytest.fixture(scope="module")
def sim():
    s = Simulation(seed=4)
    for _ in range(30):
        s.step(horizontal=(0.3, 0.2, 0.02))  # roll, yaw and position move: no column is trivially zero
    return s


def test_columns_start_with_the_historical_header():
    assert COLUMNS[: len(HISTORICAL_COLUMNS)] == HISTORICAL_COLUMNS
    assert tuple(f.name for f in fields(TimeSeries))[: len(COLUMNS)] == COLUMNS


def test_row_from_a_frame_is_the_row_the_recorder_always_wrote(sim):
    f = sim.last_frame
    t, s, r, w = f.truth, f.sample, f.reference, f.wrench
    expected = (f.t_s, t.depth_m, t.eta[4], t.eta[3], t.eta[5], t.eta[0], t.eta[1], s.depth_m, s.pitch_rad,
                s.depth_rate_mps, r.depth_m, r.pitch_rad, w.tau_z_n, w.tau_theta_nm)
    assert row_from(f.t_s, truth=t, measured=s, reference=r, commanded=w)[: len(expected)] == expected


def test_timeseries_holds_the_recorded_rows_and_writes_them_in_order(sim):
    ts = sim.timeseries()
    last = sim.last_frame
    row = row_from(last.t_s, truth=last.truth, measured=last.sample, reference=last.reference,
                   commanded=last.wrench)
    assert tuple(getattr(ts, name)[-1] for name in COLUMNS) == row
    header = ts.to_csv().splitlines()[0].split(",")
    thrusters = [name for names in THRUSTER_COLUMNS.values() for name in names]
    assert header[: len(COLUMNS) + 18] == [*COLUMNS, *thrusters]


def test_from_scalars_wants_one_array_per_column():
    n = np.zeros(3)
    blocks: dict[str, Any] = {"thrust_n": np.zeros((3, 6)), "thrust_cmd_n": np.zeros((3, 6)), "saturated": np.zeros((3, 6), bool)}
    assert len(TimeSeries.from_scalars([n] * len(COLUMNS), **blocks)) == 3
    with pytest.raises(ValueError, match=f"{len(COLUMNS) - 1} scalar columns, expected {len(COLUMNS)}"):
        TimeSeries.from_scalars([n] * (len(COLUMNS) - 1), **blocks)


def test_a_row_of_floats_is_a_recorded_row():
    """RecordedRow[float] is one period: the same fields as the series' columns."""
    row = RecordedRow(*range(len(COLUMNS)))
    assert [getattr(row, name) for name in COLUMNS] == list(range(len(COLUMNS)))
