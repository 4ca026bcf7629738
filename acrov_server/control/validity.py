"""Validity of each measurement a telemetry frame carries: from the sample check, the link and the failsafes.

The sample check replaces a bad packet (or a bad depth) by the last good values; the frame
then carries those held values, and this says so, per measurement, with the age of the last
valid sample, so that no client draws a held number as a live one (docs/server.md, "validity").
"""

from __future__ import annotations

from acrov_core.sensing.sample_check import SensorStatus

from acrov_server.backends.link import LinkStats
from .telemetry_frame import MeasurementValidity, ValidityOut

__all__ = ["frame_validity"]

_LIVE = MeasurementValidity.model_construct(valid=True, age_s=0.0, reason=None)


def _invalid(age_s: float, reason: str) -> MeasurementValidity:
    return MeasurementValidity.model_construct(valid=False, age_s=max(0.0, float(age_s)), reason=reason)


def frame_validity(status: SensorStatus, *, link_lost: bool, power_stage_silent: bool = False,
                   link: LinkStats | None = None) -> ValidityOut:
    """The frame's validity for this period's sensor verdict.

    Parameters
    ----------
    status : SensorStatus
        The sample check's verdict on this period's packet (ages in vehicle time [s]).
    link_lost : bool
        The sensor failsafe's row: no valid packet for ``fs_sensor_timeout_s``.
    power_stage_silent : bool
        The power stage's row: thrust packets go out unconfirmed.
    link : LinkStats or None
        The hardware link (None on the simulator): the age of the power stage's last status.
    """
    # An attitude bad or missing: the whole packet was held, its rates with it.
    attitude_reason = next((r for r in status.reasons if not r.startswith("depth")), "missing")
    attitude = _LIVE if status.received and status.attitude_ok else _invalid(status.since_good_s, attitude_reason)
    if link_lost:
        attitude = _invalid(status.since_good_s, "sensor_link_lost")
    depth_reason = next((r for r in status.reasons if r.startswith("depth") or r == "missing"), "missing")
    depth = _LIVE if status.received and status.depth_ok else _invalid(status.since_depth_good_s, depth_reason)
    if link_lost:
        depth = _invalid(max(status.since_depth_good_s, status.since_good_s), "sensor_link_lost")
    if link_lost:
        thrust = _invalid(status.since_good_s, "sensor_link_lost")
    elif power_stage_silent:
        age = link.status_age_s if link is not None and link.status_age_s is not None else 0.0
        thrust = _invalid(age, "power_stage_silent")
    else:
        thrust = _LIVE
    return ValidityOut.model_construct(sensor_link=not link_lost, depth=depth, attitude=attitude, rates=attitude,
                                       thrust=thrust)
