"""Depth and pitch trajectories: the one schema, its interpolation, its files, planners and feasibility.

A :class:`Trajectory` is a name and a list of points ``{t_s, depth_m, pitch_rad}`` with t_s
strictly increasing from 0, used alike by files (JSON or CSV), the server and the client.
The package is split by concern, and every public name is importable from here:

- :mod:`~acrov_core.trajectories.schema`: the pydantic models and the messages that name
  what is wrong (:class:`TrajectoryPoint`, :class:`Trajectory`, :class:`TrajectoryError`);
- :mod:`~acrov_core.trajectories.interpolation`: how the points are joined (``smoothstep``
  or ``pchip``) into references with rates and accelerations (:class:`PlanReference`);
- :mod:`~acrov_core.trajectories.io`: CSV and JSON files (:func:`load_trajectory`);
- :mod:`~acrov_core.trajectories.planners`: the thesis' profile and the dam scan;
- :mod:`~acrov_core.trajectories.feasibility`: whether the vertical thrusters can fly a plan,
  from the reduced depth-pitch model (:func:`check_feasibility`, :func:`envelope`).
"""

from .feasibility import Envelope, Feasibility, check_feasibility, envelope
from .interpolation import (
    SMOOTHSTEP_PEAK_RATE_FACTOR,
    THROUGH_POINT_TOLERANCE,
    Interpolation,
    PlanReference,
    ReferenceArrays,
)
from .io import load_trajectory, trajectory_from_csv
from .planners import MAX_SCAN_LEVELS, DamScanParams, dam_scan, thesis_profile
from .schema import (
    CSV_HEADER,
    MAX_DURATION_S,
    MAX_NAME_LENGTH,
    MAX_POINTS,
    MAX_PROBLEMS,
    Trajectory,
    TrajectoryError,
    TrajectoryPoint,
    describe_validation_error,
)

__all__ = [
    "MAX_POINTS",
    "MAX_DURATION_S",
    "MAX_NAME_LENGTH",
    "MAX_PROBLEMS",
    "CSV_HEADER",
    "THROUGH_POINT_TOLERANCE",
    "SMOOTHSTEP_PEAK_RATE_FACTOR",
    "MAX_SCAN_LEVELS",
    "Interpolation",
    "TrajectoryPoint",
    "Trajectory",
    "PlanReference",
    "TrajectoryError",
    "ReferenceArrays",
    "describe_validation_error",
    "load_trajectory",
    "trajectory_from_csv",
    "thesis_profile",
    "DamScanParams",
    "dam_scan",
    "Envelope",
    "Feasibility",
    "envelope",
    "check_feasibility",
]
