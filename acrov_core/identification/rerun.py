"""Feed a recording's sensor stream through a controller offline and compare its commands.

``acrov recording rerun PATH --controller NAME`` (the CLI is the server's, the logic here): the
recorded sensor packets (every measured column: depth, roll, pitch, yaw, the depth-rate
estimate, the three Euler-angle rates and ``valid``), in order, with the recorded references
(value, rate and acceleration: the feed-forward), go through controller ``NAME`` exactly as
the server fed them to the one it flew:

- a period in which the recorded controller drove no axis (manual, disarmed, e-stop, after the
  ascent) does not step the controller, as on the server;
- the first period of each driven stretch after such periods *engages* the controller first,
  bumplessly, from the previous period's packet and the wrench applied then (from the recorded
  commands of thrusters 5 and 6), holding that packet's depth and pitch: what the server does
  when an axis is engaged from manual or on arming; a recording whose first row is driven (a
  reset that flies a plan from t = 0, or ``acrov run``) starts with a fresh controller;
- an axis driven in one period but not the other goes through the server's per-axis mixer
  (:class:`~acrov_core.controllers.axis_mixer.AxisMixer`) with the recorded command on the manual axis,
  and the allocation and saturation are ``acrov run``'s (:func:`~acrov_core.closed_loop.simulation.control_period`),
  so the controller's feedback (applied wrench, saturation) is what its own commands would
  have got;
- re-running the recorded controller without ``gains`` starts from the recorded gains
  (``meta.json``) and replays the gain edits of ``events.jsonl`` at the period they took
  effect; otherwise the gains are fixed for the whole stream.

The comparison is per axis, over the periods in which the recorded controller drove that axis
(``driven_depth``, ``driven_pitch``; every period of an ``acrov run`` CSV, which has no mode):
RMS and maximum of (rerun - recorded) of the command *before* saturation (``tau_z_n`` [N],
``tau_theta_nm`` [N m]). The recorded controller's own rerun of a stretch without mode
changes reproduces the server's commands exactly (the recording's floats are written with
``repr``); ``acrov run``'s CSV is written with 6 significant digits, so its rerun matches to
that rounding only. A controller switch in the recording is not replayed: the rerun flies
one controller throughout.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from acrov_core.controllers.axis_mixer import AxisMixer
from acrov_core.controllers.base import Controller
from acrov_core.controllers.registry import controller_class, make_controller
from acrov_core.errors import UserError, describe_errors
from acrov_core.recording.recordings import read_rows, recording_csv
from acrov_core.experiments.scenarios import load_scenario
from acrov_core.sensing.sensors import SensorParams
from acrov_core.signals import Reference, SensorSample, Wrench
from acrov_core.closed_loop.simulation import SimConfig, control_period

__all__ = ["SAMPLE_COLUMNS", "REFERENCE_COLUMNS", "RecordedStream", "AxisDifference", "RerunResult",
           "read_stream", "rerun", "parse_gains"]

#: The recorded packet: SensorSample field -> CSV column.
SAMPLE_COLUMNS: dict[str, str] = {
    "depth_m": "depth_meas_m", "roll_rad": "roll_meas_rad", "pitch_rad": "pitch_meas_rad", "yaw_rad": "yaw_meas_rad",
    "depth_rate_mps": "depth_rate_est_mps", "roll_rate_radps": "roll_rate_meas_radps",
    "pitch_rate_radps": "pitch_rate_meas_radps", "yaw_rate_radps": "yaw_rate_meas_radps",
}
#: The recorded reference: Reference field -> CSV column.
REFERENCE_COLUMNS: dict[str, str] = {
    "depth_m": "ref_depth_m", "pitch_rad": "ref_pitch_rad", "depth_rate_mps": "ref_depth_rate_mps",
    "pitch_rate_radps": "ref_pitch_rate_radps", "depth_acc_mps2": "ref_depth_acc_mps2",
    "pitch_acc_radps2": "ref_pitch_acc_radps2",
}
_COMMAND_COLUMNS = ("tau_z_n", "tau_theta_nm")
_APPLIED_COLUMNS = ("thrust5_cmd_n", "thrust6_cmd_n")  # after saturation: the applied wrench
_NEEDED = ("t_s", *SAMPLE_COLUMNS.values(), "valid_meas", *REFERENCE_COLUMNS.values(), *_COMMAND_COLUMNS,
           *_APPLIED_COLUMNS)
_GAIN_EVENTS = ("gains", "gains_revert", "controller")
_EPS_S = 1e-9


@dataclass(frozen=True)
class RecordedStream:
    """What a rerun needs of a recording: its packets, references, commands and modes, in order.

    Attributes
    ----------
    path : Path
        The CSV read.
    t_s : ndarray
        Vehicle time of each period [s].
    samples, references : list
        The packet the controller saw and its reference, per period.
    commanded_n : ndarray, shape (n, 2)
        The recorded command before saturation: tau_z [N], tau_theta [N m].
    vertical_cmd_n : ndarray, shape (n, 2)
        The recorded saturated commands of thrusters 5 and 6 [N].
    driven : ndarray of bool, shape (n, 2)
        Whether the recorded controller drove depth and pitch in each period.
    controller : str or None
        The recorded controller (the first row's, else the metadata's).
    gains : dict or None
        The recorded controller's gains at the start (``meta.json``).
    gain_events : list of (t_s, controller, gains)
        The recorded gain changes, in order.
    scenario : str
        The scenario whose vehicle (thrusters, limits) the recording flew.
    period_s : float
        The control period [s].
    """

    path: Path
    t_s: np.ndarray
    samples: list[SensorSample]
    references: list[Reference]
    commanded_n: np.ndarray
    vertical_cmd_n: np.ndarray
    driven: np.ndarray
    controller: str | None
    gains: dict[str, Any] | None
    gain_events: list[tuple[float, str, dict[str, Any]]] = field(default_factory=list)
    scenario: str = "nominal"
    period_s: float = 0.1

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


@dataclass(frozen=True)
class AxisDifference:
    """One axis' comparison: rerun minus recorded command, over the periods the controller drove it."""

    periods: int
    """Periods compared (driven, both commands finite)"""
    rms_diff: float | None
    """RMS of the difference (N for depth, N m for pitch; None: no period)"""
    max_diff: float | None
    """Largest |difference|"""
    max_diff_t_s: float | None
    """When the largest difference occurred [s]"""
    rms_recorded: float | None
    """RMS of the recorded command over the same periods (the scale of the difference)"""

    def as_dict(self, unit: str) -> dict[str, Any]:
        return {"periods": self.periods, f"rms_diff_{unit}": self.rms_diff, f"max_diff_{unit}": self.max_diff,
                "max_diff_t_s": self.max_diff_t_s, f"rms_recorded_{unit}": self.rms_recorded}


@dataclass(frozen=True)
class RerunResult:
    """A rerun: the controller flown, its commands and the per-axis comparison."""

    path: Path
    controller: str
    gains: dict[str, Any]
    """The gains at the start (the recorded edits, if replayed, follow)"""
    recorded_controller: str | None
    gain_changes_replayed: int
    t_s: np.ndarray
    commands_n: np.ndarray
    """The rerun's command before saturation per period (NaN where it was not stepped)"""
    depth: AxisDifference
    pitch: AxisDifference
    segments: list[tuple[float, float, int]]
    """The driven stretches: (first t_s, last t_s, periods)"""

    def summary(self) -> dict[str, Any]:
        """The JSON of ``acrov recording rerun --json``."""
        return {"path": str(self.path), "controller": self.controller, "gains": self.gains,
                "recorded_controller": self.recorded_controller, "periods": len(self.t_s),
                "gain_changes_replayed": self.gain_changes_replayed,
                "depth": self.depth.as_dict("n"), "pitch": self.pitch.as_dict("nm"),
                "segments": [{"start_t_s": a, "end_t_s": b, "periods": n} for a, b, n in self.segments]}


# --- reading ------------------------------------------------------------------------------------
def _json_file(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _rows(csv_path: Path) -> tuple[dict[str, int], list[list[str]]]:
    try:
        index, rows = read_rows(csv_path, needed=_NEEDED)
    except UserError as exc:
        if "missing columns" not in str(exc):
            raise
        raise UserError(f"{exc} to rerun it (recorded before the whole sensor packet was)") from None
    if not rows:
        raise UserError(f"{csv_path}: no rows")
    return index, rows


def _gain_events(folder: Path) -> list[tuple[float, str, dict[str, Any]]]:
    """(t_s, controller, gains) of each recorded gain edit, revert and controller switch."""
    out = []
    try:
        lines = (folder / "events.jsonl").read_text().splitlines()
    except OSError:
        return []
    for line in lines:
        try:
            e = json.loads(line)
        except ValueError:
            continue  # a line cut by a kill
        if isinstance(e, dict) and e.get("kind") in _GAIN_EVENTS and isinstance(e.get("gains"), dict):
            out.append((float(e["t_s"]), str(e.get("controller", e.get("name"))), e["gains"]))
    return out


def read_stream(path: Path) -> RecordedStream:
    """A recording's sensor stream and commands; :class:`UserError` (one line) if it cannot be rerun.

    Parameters
    ----------
    path : Path
        A recording folder (``runs/recordings/ID``), its ``telemetry.csv``, or an ``acrov run``
        folder or ``timeseries.csv``.
    """
    csv_path = recording_csv(Path(path))
    folder = csv_path.parent
    index, rows = _rows(csv_path)
    meta = _json_file(folder / "meta.json") or _json_file(folder / "metrics.json")  # server, else acrov run

    def col(name: str) -> np.ndarray:
        i = index[name]
        return np.array([float(r[i]) if r[i] != "" else math.nan for r in rows], dtype=float)

    try:
        t = col("t_s")
        packet = {f: col(c) for f, c in SAMPLE_COLUMNS.items()}
        valid = col("valid_meas")
        ref = {f: col(c) for f, c in REFERENCE_COLUMNS.items()}
        commanded = np.column_stack([col(c) for c in _COMMAND_COLUMNS])
        vertical = np.column_stack([col(c) for c in _APPLIED_COLUMNS])
        driven = np.column_stack([col(c) > 0.5 if c in index else np.ones(len(rows), bool)
                                  for c in ("driven_depth", "driven_pitch")])
    except (ValueError, IndexError) as exc:
        raise UserError(f"{csv_path}: malformed row ({exc})") from None
    samples = [_sample(float(t[i]), {f: float(v[i]) for f, v in packet.items()}, bool(valid[i] > 0.5))
               for i in range(len(rows))]
    references = [Reference(**{f: float(v[i]) for f, v in ref.items()}) for i in range(len(rows))]
    ci = index.get("controller")
    recorded = rows[0][ci] if ci is not None and rows[0][ci] else meta.get("controller")
    period = meta.get("period_s") or (float(t[1] - t[0]) if len(t) > 1 else 0.1)
    gains = meta.get("gains") if isinstance(meta.get("gains"), dict) else None
    return RecordedStream(path=csv_path, t_s=t, samples=samples, references=references, commanded_n=commanded,
                          vertical_cmd_n=vertical, driven=driven, controller=recorded, gains=gains,
                          gain_events=_gain_events(folder), scenario=str(meta.get("scenario") or "nominal"),
                          period_s=float(period))


def _sample(t_s: float, values: dict[str, float], valid: bool) -> SensorSample:
    # Any: the packet's fields by name (mypy would hold the floats against the bool fields).
    fields: dict[str, Any] = {**values, "t_s": t_s, "valid": valid}
    return SensorSample(**fields)


def parse_gains(text: str | None) -> dict[str, Any] | None:
    """``--gains`` as a JSON object (None: not given); :class:`UserError` if it is not one."""
    if text is None:
        return None
    try:
        gains = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserError(f"--gains: not JSON ({exc.msg} at character {exc.pos})") from None
    if not isinstance(gains, dict):
        raise UserError("--gains: expected a JSON object of gains, e.g. '{\"depth_kp\": 6}'")
    return gains


# --- rerunning ----------------------------------------------------------------------------------
def _config(stream: RecordedStream) -> SimConfig:
    """The recorded vehicle's parameters, at the recorded control period."""
    config = load_scenario(stream.scenario).config()
    if abs(config.sensors.period_s - stream.period_s) > 1e-9:
        sensors = SensorParams.model_validate({**config.sensors.model_dump(), "period_s": stream.period_s})
        config = config.model_copy(update={"sensors": sensors})
    return config


def _controller(stream: RecordedStream, name: str, gains: Mapping[str, Any] | None,
                config: SimConfig) -> tuple[Controller[Any], bool]:
    """The controller to fly, and whether the recorded gain edits are replayed on it."""
    from pydantic import ValidationError

    controller_class(name)  # an unknown name: UserError listing the known ones
    same = name == stream.controller
    base = stream.gains if same and stream.gains is not None else {}  # --gains edits the recorded gains
    replay = gains is None and same
    try:
        return make_controller(name, {**base, **dict(gains or {})}, context=config.controller_context()), replay
    except ValidationError as exc:
        raise UserError(f"--gains: {'; '.join(describe_errors(exc))}") from None


def _segments(t: np.ndarray, stepped: np.ndarray) -> list[tuple[float, float, int]]:
    out, start = [], None
    for i, on in enumerate(stepped):
        if on and start is None:
            start = i
        if start is not None and (not on or i == len(stepped) - 1):
            end = i if on else i - 1
            out.append((float(t[start]), float(t[end]), end - start + 1))
            start = None
    return out


def _compare(t: np.ndarray, rerun: np.ndarray, recorded: np.ndarray, driven: np.ndarray) -> AxisDifference:
    use = driven & np.isfinite(rerun) & np.isfinite(recorded)
    if not use.any():
        return AxisDifference(0, None, None, None, None)
    diff = rerun[use] - recorded[use]
    k = int(np.argmax(np.abs(diff)))
    return AxisDifference(int(use.sum()), float(np.sqrt(np.mean(diff ** 2))), float(abs(diff[k])),
                          float(t[use][k]), float(np.sqrt(np.mean(recorded[use] ** 2))))


def rerun(stream: RecordedStream, controller: str, *, gains: Mapping[str, Any] | None = None) -> RerunResult:
    """Fly ``controller`` on the recorded stream (see the module docstring) and compare its commands.

    Parameters
    ----------
    stream : RecordedStream
        From :func:`read_stream`.
    controller : str
        A registered controller's name.
    gains : mapping or None
        Partial gains: over the recorded ones when ``controller`` is the recorded controller,
        else over its defaults. None re-runs the recorded controller with its recorded gains
        and their edits.

    Returns
    -------
    RerunResult
    """
    config = _config(stream)
    law, replay = _controller(stream, controller, gains, config)
    mixer = AxisMixer(law)
    pair = config.thrusters.vertical_pair()
    pending = [e for e in stream.gain_events if replay and e[1] == controller]
    replayed = 0
    start_gains = law.gains.model_dump(mode="json")
    n = len(stream)
    out = np.full((n, 2), math.nan)
    for i in range(n):
        while pending and pending[0][0] <= stream.t_s[i] + _EPS_S:  # an edit takes effect at the next period
            law.set_gains(pending.pop(0)[2])
            replayed += 1
        driven = stream.driven[i]
        if not driven.any():
            continue
        if i > 0 and not stream.driven[i - 1].any():  # engaged from manual (or armed): bumpless, as the server
            prev = stream.samples[i - 1]
            applied = Wrench(*pair.combine(*(float(f) for f in stream.vertical_cmd_n[i - 1])))
            mixer.engage(prev, applied, Reference.hold(prev.depth_m, prev.pitch_rad))
        recorded = stream.commanded_n[i]
        mixer.override = (None if driven[0] else float(recorded[0]), None if driven[1] else float(recorded[1]))
        result = control_period(mixer, stream.samples[i], stream.references[i], manual=None,
                                horizontal=(0.0, 0.0, 0.0), thrusters=config.thrusters, pair=pair)
        out[i] = (result.wrench.tau_z_n, result.wrench.tau_theta_nm)
    t = stream.t_s
    return RerunResult(path=stream.path, controller=controller, gains=start_gains,
                       recorded_controller=stream.controller, gain_changes_replayed=replayed, t_s=t, commands_n=out,
                       depth=_compare(t, out[:, 0], stream.commanded_n[:, 0], stream.driven[:, 0]),
                       pitch=_compare(t, out[:, 1], stream.commanded_n[:, 1], stream.driven[:, 1]),
                       segments=_segments(t, np.asarray(stream.driven.any(axis=1))))
