"""The recorded row: the scalar columns of one control period, named once for every recorder.

:class:`RecordedRow` declares the columns, in their CSV order, each with its name (the CSV
header, units in the name) and where its value comes from in a control period (the time,
the true state, the sensor packet, the reference or the commanded wrench). Everything else
derives from it:

- :data:`COLUMNS`, the header;
- :func:`row_from`, the values of one period, which the simulation's recorder builds from
  its :class:`~acrov_core.simulation.Frame` and the server's from its telemetry frame (the
  same attribute names in both);
- :class:`~acrov_core.timeseries.TimeSeries`, a ``RecordedRow[numpy.ndarray]``: one whole
  column per attribute, written to and read from CSV by :data:`COLUMNS`.

Adding a column is one field here. The per-thruster columns that follow the scalars in
both recordings are named by :data:`THRUSTER_COLUMNS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Generic, TypeVar

__all__ = [
    "RecordedRow",
    "COLUMNS",
    "THRUSTER_COLUMNS",
    "row_from",
]

# Where a column's value comes from: the keyword arguments of row_from.
_TIME = "t_s"
_TRUTH = "truth"  # the true state; on real hardware the sensors'
_MEASURED = "measured"  # the sensor packet the controller saw
_REFERENCE = "reference"
_COMMANDED = "commanded"  # the controller's (or the stick's) wrench before allocation and saturation

T = TypeVar("T")


def _from(source: str, attribute: str | None = None) -> dict[str, Any]:
    """A column's metadata: its value is ``source.attribute`` (the source itself if None)."""
    return {"source": source, "attribute": attribute}


@dataclass
class RecordedRow(Generic[T]):
    """The scalar columns of a recording, in CSV order (m, rad, s, N, N m).

    Generic in what one column holds: a ``RecordedRow[float]`` is one control period, and
    :class:`~acrov_core.timeseries.TimeSeries` is a ``RecordedRow[numpy.ndarray]`` with one
    array per column. The true columns are the simulator's (depth = top of the hull); the
    ``*_meas`` ones are what the controller saw.
    """

    t_s: T = field(metadata=_from(_TIME))
    depth_m: T = field(metadata=_from(_TRUTH, "depth_m"))
    pitch_rad: T = field(metadata=_from(_TRUTH, "pitch_rad"))
    roll_rad: T = field(metadata=_from(_TRUTH, "roll_rad"))
    yaw_rad: T = field(metadata=_from(_TRUTH, "yaw_rad"))
    x_m: T = field(metadata=_from(_TRUTH, "x_m"))
    y_m: T = field(metadata=_from(_TRUTH, "y_m"))
    depth_meas_m: T = field(metadata=_from(_MEASURED, "depth_m"))
    pitch_meas_rad: T = field(metadata=_from(_MEASURED, "pitch_rad"))
    depth_rate_est_mps: T = field(metadata=_from(_MEASURED, "depth_rate_mps"))
    ref_depth_m: T = field(metadata=_from(_REFERENCE, "depth_m"))
    ref_pitch_rad: T = field(metadata=_from(_REFERENCE, "pitch_rad"))
    tau_z_n: T = field(metadata=_from(_COMMANDED, "tau_z_n"))
    tau_theta_nm: T = field(metadata=_from(_COMMANDED, "tau_theta_nm"))


#: The scalar columns' names, the recordings' first CSV headers (units in the names).
COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(RecordedRow))

#: The per-thruster columns after the scalars: TimeSeries attribute -> CSV names of thrusters 1-6
#: (actual force [N], saturated command [N], whether the command hit its limit [0/1]).
THRUSTER_COLUMNS: dict[str, tuple[str, ...]] = {
    "thrust_n": tuple(f"thrust{i}_n" for i in range(1, 7)),
    "thrust_cmd_n": tuple(f"thrust{i}_cmd_n" for i in range(1, 7)),
    "saturated": tuple(f"saturated{i}" for i in range(1, 7)),
}

_GETTERS: tuple[tuple[str, str | None], ...] = tuple(
    (f.metadata["source"], f.metadata["attribute"]) for f in fields(RecordedRow)
)


def row_from(t_s: float, *, truth: object, measured: object, reference: object, commanded: object) -> tuple[Any, ...]:
    """One control period's values, in :data:`COLUMNS` order.

    The sources are read by attribute name, so the core's frame parts and the server's
    telemetry models both serve; the values are passed through as they are (a recorder
    decides how to write them).

    Parameters
    ----------
    t_s : float
        Vehicle time [s].
    truth : object
        The true state: ``depth_m``, ``pitch_rad``, ``roll_rad``, ``yaw_rad``, ``x_m``, ``y_m``.
    measured : object
        The sensor packet: ``depth_m``, ``pitch_rad``, ``depth_rate_mps``.
    reference : object
        ``depth_m``, ``pitch_rad``.
    commanded : object
        The wrench before allocation: ``tau_z_n``, ``tau_theta_nm``.
    """
    sources = {_TIME: t_s, _TRUTH: truth, _MEASURED: measured, _REFERENCE: reference, _COMMANDED: commanded}
    return tuple(sources[s] if a is None else getattr(sources[s], a) for s, a in _GETTERS)
