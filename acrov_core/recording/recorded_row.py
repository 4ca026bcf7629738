"""The recorded row: the scalar columns of one control period, named once for every recorder.

:class:`RecordedRow` declares the columns, in their CSV order, each with its name (the CSV
header, units in the name) and where its value comes from in a control period (the time,
the true state, the sensor packet, the reference or the commanded wrench). Everything else
derives from it:

- :data:`COLUMNS`, the header;
- :func:`row_from`, the values of one period, which the simulation's recorder builds from
  its :class:`~acrov_core.closed_loop.simulation.Frame` and the server's from its telemetry frame (the
  same attribute names in both);
- :class:`~acrov_core.recording.timeseries.TimeSeries`, a ``RecordedRow[numpy.ndarray]``: one whole
  column per attribute, written to and read from CSV by :data:`COLUMNS`.

Adding a column is one field here, after the others (a recording's header only grows); a
column added after the first recordings is marked ``since`` (the version of the schema
that added it) and reading a recording that lacks it fills it with NaN
(:data:`REQUIRED_COLUMNS` are the ones every recording has). The per-thruster columns that
follow the scalars in both recordings are named by :data:`THRUSTER_COLUMNS`.

Schema 2 added the rest of the sensor packet the controller saw (roll, yaw, the three
Euler-angle rates, and whether the packet was valid) and the reference's rates and
accelerations (the feed-forward), so that a recording can be fed through a controller again
offline (:mod:`acrov_core.identification.rerun`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Generic, TypeVar

__all__ = [
    "RecordedRow",
    "COLUMNS",
    "THRUSTER_COLUMNS",
    "REQUIRED_COLUMNS",
    "ADDED_COLUMNS",
    "row_from",
]

# Where a column's value comes from: the keyword arguments of row_from.
_TIME = "t_s"
_TRUTH = "truth"  # the true state; on real hardware the sensors'
_MEASURED = "measured"  # the sensor packet the controller saw
_REFERENCE = "reference"
_COMMANDED = "commanded"  # the controller's (or the stick's) wrench before allocation and saturation

T = TypeVar("T")


def _from(source: str, attribute: str | None = None, *, since: int = 1, flag: bool = False) -> dict[str, Any]:
    """A column's metadata: its value is ``source.attribute`` (the source itself if None).

    ``since`` is the schema version that added the column (1: every recording has it);
    ``flag`` writes a bool as 1.0 / 0.0, so that every scalar column reads back as a float.
    """
    return {"source": source, "attribute": attribute, "since": since, "flag": flag}


@dataclass
class RecordedRow(Generic[T]):
    """The scalar columns of a recording, in CSV order (m, rad, s, N, N m).

    Generic in what one column holds: a ``RecordedRow[float]`` is one control period, and
    :class:`~acrov_core.recording.timeseries.TimeSeries` is a ``RecordedRow[numpy.ndarray]`` with one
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
    # Schema 2: the rest of the packet the controller saw, and the reference's feed-forward.
    roll_meas_rad: T = field(metadata=_from(_MEASURED, "roll_rad", since=2))
    yaw_meas_rad: T = field(metadata=_from(_MEASURED, "yaw_rad", since=2))
    roll_rate_meas_radps: T = field(metadata=_from(_MEASURED, "roll_rate_radps", since=2))
    pitch_rate_meas_radps: T = field(metadata=_from(_MEASURED, "pitch_rate_radps", since=2))
    yaw_rate_meas_radps: T = field(metadata=_from(_MEASURED, "yaw_rate_radps", since=2))
    valid_meas: T = field(metadata=_from(_MEASURED, "valid", since=2, flag=True))
    ref_depth_rate_mps: T = field(metadata=_from(_REFERENCE, "depth_rate_mps", since=2))
    ref_pitch_rate_radps: T = field(metadata=_from(_REFERENCE, "pitch_rate_radps", since=2))
    ref_depth_acc_mps2: T = field(metadata=_from(_REFERENCE, "depth_acc_mps2", since=2))
    ref_pitch_acc_radps2: T = field(metadata=_from(_REFERENCE, "pitch_acc_radps2", since=2))


#: The scalar columns' names, the recordings' first CSV headers (units in the names).
COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(RecordedRow))

#: The columns every recording has had since the first (a recording without one of them is not one).
REQUIRED_COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(RecordedRow) if f.metadata["since"] == 1)

#: The columns added later (read as NaN from a recording made before them).
ADDED_COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(RecordedRow) if f.metadata["since"] > 1)

#: The per-thruster columns after the scalars: TimeSeries attribute -> CSV names of thrusters 1-6
#: (actual force [N], saturated command [N], whether the command hit its limit [0/1]).
THRUSTER_COLUMNS: dict[str, tuple[str, ...]] = {
    "thrust_n": tuple(f"thrust{i}_n" for i in range(1, 7)),
    "thrust_cmd_n": tuple(f"thrust{i}_cmd_n" for i in range(1, 7)),
    "saturated": tuple(f"saturated{i}" for i in range(1, 7)),
}

_GETTERS: tuple[tuple[str, str | None, bool], ...] = tuple(
    (f.metadata["source"], f.metadata["attribute"], f.metadata["flag"]) for f in fields(RecordedRow)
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
        The sensor packet: ``depth_m``, ``roll_rad``, ``pitch_rad``, ``yaw_rad``,
        ``depth_rate_mps``, ``roll_rate_radps``, ``pitch_rate_radps``, ``yaw_rate_radps``,
        ``valid`` (written 1.0 / 0.0).
    reference : object
        ``depth_m``, ``pitch_rad``, ``depth_rate_mps``, ``pitch_rate_radps``,
        ``depth_acc_mps2``, ``pitch_acc_radps2``.
    commanded : object
        The wrench before allocation: ``tau_z_n``, ``tau_theta_nm``.
    """
    result: tuple[Any, ...] = _ROW(t_s, truth, measured, reference, commanded)
    return result


def _row_function() -> Any:
    """:func:`row_from`'s body written out from :data:`_GETTERS` once: one attribute read per
    column in a single expression (a loop of getattr calls cost a sixth of a simulated
    control period). The names are the dataclass' own, so the text is the package's."""
    terms = []
    for source, attribute, flag in _GETTERS:
        term = source if attribute is None else f"{source}.{attribute}"
        terms.append(f"(1.0 if {term} else 0.0)" if flag else term)
    text = (f"def row({_TIME}, {_TRUTH}, {_MEASURED}, {_REFERENCE}, {_COMMANDED}):\n"
            f"    return ({', '.join(terms)},)\n")
    namespace: dict[str, Any] = {}
    exec(compile(text, "<recorded_row>", "exec"), namespace)  # noqa: S102 - the package's own field names
    return namespace["row"]


_ROW = _row_function()
