"""The topics of a run for Foxglove and PlotJuggler: names, JSON schemas and the messages of a period.

One definition serves the MCAP files (:mod:`acrov_core.recording.mcap_file`: ``run.mcap`` of every
server recording and of ``acrov run --out``) and the live Foxglove server
(``acrov serve --foxglove-port``), and its inverse is how :mod:`acrov_core.recording.recordings` reads
a ``run.mcap`` back as the recording's rows. Every message is JSON with a JSON schema
(``jsonschema``), so Foxglove shows it without plugins.

What goes in. A *row* is one control period as a recording writes it: a mapping from the
CSV columns (:data:`~acrov_core.recording.recordings.RECORDING_COLUMNS`, units in the names) to their
values, with ``internals`` (the controller's state) as a dict or its JSON. An *event* is one
line of ``events.jsonl`` (``kind``, ``t_s``, ``wall`` and its data). Each row gives one
message on each of

- ``/vehicle/state``: the true state (the sensors' on real hardware) and the sensor packet
  the controller saw (the ``*_meas`` columns), ``packet_fresh``;
- ``/reference``: the reference and its feed-forward (``ref_*``);
- ``/thrusters``: the commanded wrench (``tau_z_n``, ``tau_theta_nm``), each thruster's
  actual force, saturated command and saturation flag (``thrustI_n``, ``thrustI_cmd_n``,
  ``saturatedI``): thrusters 1-6, and 7, 8, ... on a vehicle with more (:func:`thrusters_topic`:
  the BlueROV2 Heavy's eight);
- ``/controller/estimates``: the controller, the mode, which axes it drove, and its
  internal state (``estimates``);
- ``/tf`` (``foxglove.FrameTransform``): the pose of ``base_link`` in ``world``;
- ``/scene`` (``foxglove.SceneUpdate``): the hull, the reference ghost, one arrow per
  thruster and the water surface;
- ``/link``, when the row has the hardware link's columns: the packet's sequence number
  and time, the link's counts.

Every column of a row is a field of exactly one of the first five (:data:`COLUMN_TOPIC`), under
its CSV name, which is what makes the file readable back. Events go to ``/mode`` (``mode``,
``arm``, ``disarm``, each message the whole mode and whether armed), ``/gains`` (edits,
reverts, saves and controller switches with the check's warnings), ``/alerts``
(``foxglove.Log``) and ``/events`` (everything else: commands, failsafes, gaps, ...). The
log time of every message is the vehicle time [ns]: the recording's own clock, the same
in the file and the CSV.

Frames. ``world`` is z up: x north, y west, z up, origin on the water surface (the
simulator's earth frame NED turned half a turn about north), because Foxglove's 3D panel
looks down -z; ``base_link`` is the body frame turned the same way (x forward, y port, z
up), at the centre of the hull (the model's centre of buoyancy, ``z = -(depth_m + h/2)``,
depth being the top of the hull). Turning both frames by C = diag(1, -1, -1) maps
R = Rz(yaw) Ry(pitch) Rx(roll) to C R C = Rz(-yaw) Ry(-pitch) Rx(roll).
"""

from __future__ import annotations

import functools
import json
import math
import re
from dataclasses import dataclass
from typing import Any, Iterable, Iterator, Mapping

from acrov_core.jsonable import jsonable
from acrov_core.plant.kinematics import quaternion_wxyz
from .recorded_row import COLUMNS as SCALAR_COLUMNS
from .recorded_row import THRUSTER_COLUMNS
from acrov_core.plant.thrusters import ThrusterParams, arrow_m_per_n, thruster_layout
from acrov_core.plant.vehicle import VehicleParams

__all__ = ["Topic", "TOPICS", "COLUMN_TOPIC", "ROW_TOPICS", "INTEGER_COLUMNS", "TEXT_COLUMNS", "SceneGeometry",
           "MessageMaker", "encode", "row_from_csv", "thruster_columns", "thrusters_topic", "is_thruster_column"]

_LINK_COUNTS = ("link_accepted", "link_lost", "link_crc_errors", "link_duplicates", "link_reordered",
                "link_last_good_age_s")
_REFERENCE = tuple(c for c in SCALAR_COLUMNS if c.startswith("ref_"))
_WRENCH = ("tau_z_n", "tau_theta_nm")
_STATE = (*(c for c in SCALAR_COLUMNS if c not in _REFERENCE and c not in _WRENCH), "packet_fresh")
_THRUSTERS = ("t_s", *_WRENCH, *(name for names in THRUSTER_COLUMNS.values() for name in names))
_ESTIMATES = ("t_s", "controller", "mode", "driven_depth", "driven_pitch")
_LINK = ("t_s", "packet_seq", "packet_time_s", *_LINK_COUNTS)

#: Columns written as integers (flags 0/1 and counts); ``controller`` and ``mode`` are text.
INTEGER_COLUMNS: frozenset[str] = frozenset({*THRUSTER_COLUMNS["saturated"], "driven_depth", "driven_pitch",
                                             "packet_fresh", "packet_seq", *_LINK_COUNTS[:-1]})
TEXT_COLUMNS: frozenset[str] = frozenset({"controller", "mode"})

_TIME = {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0},
                                          "nsec": {"type": "integer", "minimum": 0}}}
_VEC3 = {"type": "object", "properties": {a: {"type": "number"} for a in "xyz"}}
_QUAT = {"type": "object", "properties": {a: {"type": "number"} for a in "xyzw"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"type": "object", "properties": {a: {"type": "number", "minimum": 0, "maximum": 1} for a in "rgba"}}


#: A per-thruster column of any thruster (``thrust8_n``, ``thrust8_cmd_n``, ``saturated8``): group 1 is the flag's.
_THRUSTER_COLUMN = re.compile(r"thrust[1-9][0-9]*_(?:cmd_)?n|(saturated)[1-9][0-9]*")


def is_thruster_column(name: str) -> bool:
    """Whether ``name`` is a per-thruster column (of thruster 1 to 6, or beyond on a vehicle with more)."""
    return _THRUSTER_COLUMN.fullmatch(name) is not None


def thruster_columns(count: int) -> tuple[str, ...]:
    """The per-thruster columns of a vehicle of ``count`` thrusters, by kind: thrusters 1 to max(6, count).

    The six of every recording (:data:`~acrov_core.recording.recorded_row.THRUSTER_COLUMNS`; a vehicle
    with fewer leaves the rest empty) and 7, 8, ... after them in each kind.
    """
    n = max(len(THRUSTER_COLUMNS["thrust_n"]), count)
    return (*(f"thrust{i}_n" for i in range(1, n + 1)), *(f"thrust{i}_cmd_n" for i in range(1, n + 1)),
            *(f"saturated{i}" for i in range(1, n + 1)))


def _column_schema(name: str) -> dict[str, Any]:
    if name in TEXT_COLUMNS:
        return {"type": "string"}
    flag = _THRUSTER_COLUMN.fullmatch(name)
    if name in INTEGER_COLUMNS or (flag is not None and flag.group(1)):
        return {"type": ["integer", "null"]}
    return {"type": ["number", "null"]}  # null: not a number (an estimate not yet initialised), or absent


def _row_schema(title: str, columns: Iterable[str], **extra: Any) -> dict[str, Any]:
    props = {c: _column_schema(c) for c in columns}
    return {"title": title, "type": "object", "properties": {**props, **extra}}


@dataclass(frozen=True)
class Topic:
    """One topic: its name, its schema's name and its JSON schema.

    ``columns`` are the recording's columns its messages carry (empty: a derived or an
    event topic).
    """

    name: str
    schema_name: str
    schema: dict[str, Any]
    columns: tuple[str, ...] = ()

    @property
    def schema_bytes(self) -> bytes:
        return json.dumps(self.schema, separators=(",", ":")).encode()


_SCENE_ENTITY = {
    "type": "object",
    "properties": {
        "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"}, "lifetime": _TIME,
        "frame_locked": {"type": "boolean"},
        "metadata": {"type": "array", "items": {"type": "object", "properties": {"key": {"type": "string"},
                                                                                   "value": {"type": "string"}}}},
        "arrows": {"type": "array", "items": {"type": "object", "properties": {
            "pose": _POSE, "shaft_length": {"type": "number"}, "shaft_diameter": {"type": "number"},
            "head_length": {"type": "number"}, "head_diameter": {"type": "number"}, "color": _COLOR}}},
        "cubes": {"type": "array", "items": {"type": "object", "properties": {"pose": _POSE, "size": _VEC3,
                                                                              "color": _COLOR}}},
        **{k: {"type": "array", "items": {"type": "object"}} for k in
           ("spheres", "cylinders", "lines", "triangles", "texts", "models")},
    },
}

#: Every topic, by name (``/link`` only appears in a file when the hardware backend ran).
TOPICS: dict[str, Topic] = {t.name: t for t in (
    Topic("/vehicle/state", "acrov.VehicleState", _row_schema("acrov.VehicleState", _STATE), _STATE),
    Topic("/reference", "acrov.Reference", _row_schema("acrov.Reference", ("t_s", *_REFERENCE)),
          ("t_s", *_REFERENCE)),
    Topic("/thrusters", "acrov.Thrusters", _row_schema("acrov.Thrusters", _THRUSTERS), _THRUSTERS),
    Topic("/controller/estimates", "acrov.ControllerEstimates",
          _row_schema("acrov.ControllerEstimates", _ESTIMATES, estimates={
              "type": "object", "description": "The controller's internal state (units in the names)",
              "additionalProperties": {"type": ["number", "null"]}}), _ESTIMATES),
    Topic("/link", "acrov.Link", _row_schema("acrov.Link", _LINK), _LINK),
    Topic("/tf", "foxglove.FrameTransform", {
        "title": "foxglove.FrameTransform", "type": "object",
        "properties": {"timestamp": _TIME, "parent_frame_id": {"type": "string"},
                       "child_frame_id": {"type": "string"}, "translation": _VEC3, "rotation": _QUAT}}),
    Topic("/scene", "foxglove.SceneUpdate", {
        "title": "foxglove.SceneUpdate", "type": "object",
        "properties": {"deletions": {"type": "array", "items": {"type": "object"}},
                       "entities": {"type": "array", "items": _SCENE_ENTITY}}}),
    Topic("/mode", "acrov.Mode", {
        "title": "acrov.Mode", "type": "object",
        "properties": {"t_s": {"type": "number"}, "event": {"type": "string", "enum": ["start", "mode", "arm",
                                                                                        "disarm"]},
                       "active": {"type": ["string", "null"]}, "auto_depth": {"type": ["boolean", "null"]},
                       "auto_pitch": {"type": ["boolean", "null"]}, "armed": {"type": ["boolean", "null"]},
                       "reason": {"type": ["string", "null"]}}}),
    Topic("/gains", "acrov.Gains", {
        "title": "acrov.Gains", "type": "object",
        "properties": {"t_s": {"type": "number"},
                       "event": {"type": "string", "enum": ["gains", "gains_revert", "gains_save", "controller"]},
                       "controller": {"type": ["string", "null"]}, "gains": {"type": ["object", "null"]},
                       "changes": {"type": ["object", "null"]},
                       "warnings": {"type": "array", "items": {"type": "string"}}}}),
    Topic("/alerts", "foxglove.Log", {
        "title": "foxglove.Log", "type": "object",
        "properties": {"timestamp": _TIME, "level": {"type": "integer", "minimum": 0, "maximum": 5,
                                                     "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
                       "message": {"type": "string"}, "name": {"type": "string"}, "file": {"type": "string"},
                       "line": {"type": "integer", "minimum": 0}}}),
    Topic("/events", "acrov.Event", {
        "title": "acrov.Event", "type": "object",
        "properties": {"t_s": {"type": "number"}, "kind": {"type": "string"}, "wall": {"type": ["number", "null"]},
                       "data": {"type": "object"}}}),
    Topic("/camera", "foxglove.CompressedImage", {
        "title": "foxglove.CompressedImage", "type": "object",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"},
                       "data": {"type": "string", "contentEncoding": "base64"}, "format": {"type": "string"}}}),
    Topic("/marks", "acrov.Mark", {
        "title": "acrov.Mark", "type": "object",
        "properties": {"t_s": {"type": "number"}, "event": {"type": "string", "enum": ["mark", "mark_edit"]},
                       "id": {"type": "string"}, "note": {"type": "string"},
                       "severity": {"type": "string", "enum": ["info", "minor", "major", "critical"]},
                       "source": {"type": "string"}, "snapshot": {"type": ["string", "null"]},
                       "telemetry": {"type": ["object", "null"]}, "plan": {"type": ["object", "null"]}}}),
)}

@functools.lru_cache(maxsize=16)
def thrusters_topic(count: int) -> Topic:
    """``/thrusters`` for a vehicle of ``count`` thrusters (:func:`thruster_columns`); six or fewer: ``TOPICS``'."""
    columns = ("t_s", *_WRENCH, *thruster_columns(count))
    return Topic("/thrusters", "acrov.Thrusters", _row_schema("acrov.Thrusters", columns), columns)


#: The topics a row fills, in the order of a period's messages (``/link`` only with the link's columns).
ROW_TOPICS: tuple[str, ...] = ("/vehicle/state", "/reference", "/thrusters", "/controller/estimates", "/link",
                               "/tf", "/scene")

#: Each column of a recording -> the topic that carries it (``t_s`` is in every row topic; this says ``/vehicle/state``).
COLUMN_TOPIC: dict[str, str] = {}
for _name in ROW_TOPICS:
    for _column in TOPICS[_name].columns:
        COLUMN_TOPIC.setdefault(_column, _name)

_MODE_EVENTS = frozenset({"mode", "arm", "disarm"})
_GAIN_EVENTS = frozenset({"gains", "gains_revert", "gains_save", "controller"})
_MARK_EVENTS = frozenset({"mark", "mark_edit"})
_MARK_FIELDS = ("id", "note", "severity", "source", "snapshot", "telemetry", "plan")
_LOG_LEVEL = {"info": 2, "warning": 3, "critical": 4}


@dataclass(frozen=True)
class SceneGeometry:
    """What ``/scene`` draws: the hull's size [m], the thrusters' mounts and their force limit [N]."""

    hull_m: tuple[float, float, float] = (0.154, 0.149, 0.152)
    thrusters: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = ()
    limit_n: float = 1.1

    @classmethod
    def of(cls, vehicle: VehicleParams, thrusters: ThrusterParams) -> "SceneGeometry":
        """The geometry of a vehicle and its thrusters (body frame, z down, as :mod:`acrov_core.plant.thrusters`)."""
        return cls(hull_m=(vehicle.hull_length_m, vehicle.hull_width_m, vehicle.hull_height_m),
                   thrusters=tuple((g.position, g.direction) for g in thruster_layout(thrusters)),
                   limit_n=thrusters.limit_n)

    @classmethod
    def default(cls) -> "SceneGeometry":
        """The AC-ROV of Appendix E with the default thrusters."""
        return cls.of(VehicleParams(), ThrusterParams())


def encode(message: Mapping[str, Any]) -> bytes:
    """Strict JSON of a message (NaN and infinities become null)."""
    try:
        return json.dumps(message, allow_nan=False, separators=(",", ":")).encode()
    except ValueError:
        return json.dumps(jsonable(message), allow_nan=False, separators=(",", ":")).encode()


def _stamp(t_s: float) -> dict[str, int]:
    ns = max(0, round(t_s * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _num(value: Any, default: float = 0.0) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        return default
    return x if math.isfinite(x) else default


def _xyzw(wxyz: tuple[float, float, float, float]) -> dict[str, float]:
    w, x, y, z = wxyz
    return {"x": x, "y": y, "z": z, "w": w}


def _flu(v: tuple[float, float, float]) -> tuple[float, float, float]:
    """A body or earth vector, z down -> z up (C = diag(1, -1, -1))."""
    return v[0], -v[1], -v[2]


def _arrow_orientation(d: tuple[float, float, float]) -> dict[str, float]:
    """The quaternion turning +x onto the unit vector ``d`` (an arrow points along its pose's +x)."""
    dot = d[0]
    if dot < -0.999999:
        return {"x": 0.0, "y": 0.0, "z": 1.0, "w": 0.0}  # half a turn about z
    axis = (0.0, -d[2], d[1])  # x cross d
    w = 1.0 + dot
    n = math.sqrt(w * w + axis[1] ** 2 + axis[2] ** 2)
    return {"x": 0.0, "y": axis[1] / n, "z": axis[2] / n, "w": w / n}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
_HULL = _color(0.98, 0.78, 0.16)
_GHOST = _color(0.24, 0.86, 1.0, 0.35)
_THRUST = _color(0.24, 0.9, 0.47)
_SATURATED = _color(1.0, 0.16, 0.16)
_WATER = _color(0.2, 0.45, 0.9, 0.15)


class MessageMaker:
    """The messages of each row and event, in order: ``(topic, log time [ns], message)``.

    Stateful only for ``/mode``, whose every message tells the whole mode and whether armed
    (the events carry one change each).

    Parameters
    ----------
    geometry : SceneGeometry
        What ``/scene`` draws.
    mode : mapping, optional
        The mode at the start (``active``, ``auto_depth``, ``auto_pitch``) and ``armed``: a
        ``start`` message on ``/mode`` with the first row. Without it, ``/mode`` has the
        events only.
    """

    def __init__(self, geometry: SceneGeometry, *, mode: Mapping[str, Any] | None = None) -> None:
        self.geometry = geometry
        #: The topics this vehicle's messages go on: ``/thrusters`` carries each of its thrusters.
        self.topics: dict[str, Topic] = {**TOPICS, "/thrusters": thrusters_topic(len(geometry.thrusters))}
        self._mode: dict[str, Any] = {"active": None, "auto_depth": None, "auto_pitch": None, "armed": None}
        self._start_pending = mode is not None
        if mode is not None:
            self._mode.update({k: mode.get(k) for k in self._mode})

    def row(self, row: Mapping[str, Any]) -> Iterator[tuple[str, int, dict[str, Any]]]:
        """The messages of one period (``/link`` only when the row has the link's counts)."""
        t = float(row["t_s"])
        ns = max(0, round(t * 1e9))
        if self._start_pending:
            self._start_pending = False
            yield "/mode", ns, {"t_s": t, "event": "start", **self._mode, "reason": None}
        for name in ROW_TOPICS[:5]:
            topic = self.topics[name]
            if name == "/link" and row.get("link_accepted") is None:
                continue
            message = {c: row.get(c) for c in topic.columns}
            if name == "/controller/estimates":
                message["estimates"] = _internals(row.get("internals"))
            yield name, ns, message
        yield "/tf", ns, self._transform(row, t)
        yield "/scene", ns, self._scene(row, t)

    def event(self, event: Mapping[str, Any]) -> Iterator[tuple[str, int, dict[str, Any]]]:
        """The message of one event (one line of ``events.jsonl``)."""
        kind = str(event.get("kind"))
        t = _num(event.get("t_s"))
        ns = max(0, round(t * 1e9))
        data = {k: v for k, v in event.items() if k not in ("kind", "t_s", "wall")}
        if kind in _MODE_EVENTS:
            if kind == "mode":
                self._mode.update({k: data.get(k) for k in ("active", "auto_depth", "auto_pitch")})
            else:
                self._mode["armed"] = kind == "arm"
            yield "/mode", ns, {"t_s": t, "event": kind, **self._mode, "reason": data.get("reason")}
        elif kind in _GAIN_EVENTS:
            yield "/gains", ns, {"t_s": t, "event": kind, "controller": data.get("controller", data.get("name")),
                                 "gains": data.get("gains"), "changes": data.get("changes"),
                                 "warnings": [str(w) for w in data.get("warnings") or []]}
        elif kind == "alert":
            yield "/alerts", ns, {"timestamp": _stamp(t), "level": _LOG_LEVEL.get(str(data.get("severity")), 2),
                                  "message": f"{data.get('event', '')} {data.get('code', '')}: "
                                             f"{data.get('message', '')}".strip(),
                                  "name": str(data.get("code", "")), "file": "", "line": 0}
        elif kind in _MARK_EVENTS:
            yield "/marks", ns, {"t_s": t, "event": kind, **{k: data.get(k) for k in _MARK_FIELDS}}
        else:
            yield "/events", ns, {"t_s": t, "kind": kind, "wall": event.get("wall"), "data": data}

    def image(self, t_s: float, jpeg: bytes, *, frame_id: str = "camera") -> tuple[str, int, dict[str, Any]]:
        """The ``/camera`` message of one JPEG taken at vehicle time ``t_s`` [s]."""
        import base64

        return "/camera", max(0, round(t_s * 1e9)), {"timestamp": _stamp(t_s), "frame_id": frame_id,
                                                     "data": base64.b64encode(jpeg).decode(), "format": "jpeg"}

    # --- the 3D view ---------------------------------------------------------------------
    def _pose_world(self, depth_m: float, pitch_rad: float, roll_rad: float, yaw_rad: float, x_m: float,
                    y_m: float) -> dict[str, Any]:
        h = self.geometry.hull_m[2]
        x, y, z = _flu((x_m, y_m, depth_m + 0.5 * h))
        return {"position": {"x": x, "y": y, "z": z},
                "orientation": _xyzw(quaternion_wxyz(roll_rad, -pitch_rad, -yaw_rad))}

    def _transform(self, row: Mapping[str, Any], t: float) -> dict[str, Any]:
        pose = self._pose_world(_num(row.get("depth_m")), _num(row.get("pitch_rad")), _num(row.get("roll_rad")),
                                _num(row.get("yaw_rad")), _num(row.get("x_m")), _num(row.get("y_m")))
        return {"timestamp": _stamp(t), "parent_frame_id": "world", "child_frame_id": "base_link",
                "translation": pose["position"], "rotation": pose["orientation"]}

    def _entity(self, t: float, frame: str, id_: str, **shapes: Any) -> dict[str, Any]:
        return {"timestamp": _stamp(t), "frame_id": frame, "id": id_, "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": True, "metadata": [], **shapes}

    def _scene(self, row: Mapping[str, Any], t: float) -> dict[str, Any]:
        g = self.geometry
        size = {"x": g.hull_m[0], "y": g.hull_m[1], "z": g.hull_m[2]}
        centre = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": _IDENTITY}
        arrows = []
        scale = arrow_m_per_n(g.limit_n)
        for i, (position, direction) in enumerate(g.thrusters, start=1):
            force = _num(row.get(f"thrust{i}_n"))
            d = _flu(direction)
            d = (d[0] * (1 if force >= 0 else -1), d[1] * (1 if force >= 0 else -1), d[2] * (1 if force >= 0 else -1))
            p = _flu(position)
            length = max(abs(force) * scale, 1e-3)
            # The arrow ends at the mount, pointing the way the thruster pushes the vehicle.
            start = {"x": p[0] - d[0] * length, "y": p[1] - d[1] * length, "z": p[2] - d[2] * length}
            saturated = bool(_num(row.get(f"saturated{i}")))
            arrows.append({"pose": {"position": start, "orientation": _arrow_orientation(d)},
                           "shaft_length": 0.75 * length, "shaft_diameter": 0.008, "head_length": 0.25 * length,
                           "head_diameter": 0.02, "color": _SATURATED if saturated else _THRUST})
        ghost = self._pose_world(_num(row.get("ref_depth_m")), _num(row.get("ref_pitch_rad")), 0.0, 0.0,
                                 _num(row.get("x_m")), _num(row.get("y_m")))
        water = {"pose": {"position": {"x": 0.0, "y": 0.0, "z": -0.0005}, "orientation": _IDENTITY},
                 "size": {"x": 4.0, "y": 4.0, "z": 0.001}, "color": _WATER}
        return {"deletions": [], "entities": [
            self._entity(t, "base_link", "hull", cubes=[{"pose": centre, "size": size, "color": _HULL}]),
            self._entity(t, "base_link", "thrusters", arrows=arrows),
            self._entity(t, "world", "reference", cubes=[{"pose": ghost, "size": size, "color": _GHOST}]),
            self._entity(t, "world", "surface", cubes=[water]),
        ]}


def _internals(value: Any) -> dict[str, Any]:
    if not value:
        return {}
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except ValueError:
            return {}
    return dict(value) if isinstance(value, Mapping) else {}


def row_from_csv(header: Mapping[str, int], fields: list[str]) -> dict[str, Any]:
    """A CSV row (strings) as a row of values: numbers, integers, text, ``internals`` as JSON text.

    An empty cell (a column the backend does not have) is None; an ``acrov run`` CSV's
    internals (plain columns after the recording's) are gathered into ``internals``.
    """
    row: dict[str, Any] = {}
    internals: dict[str, float | None] = {}
    for name, i in header.items():
        text = fields[i] if i < len(fields) else ""
        if name == "internals":
            row[name] = text
        elif name in TEXT_COLUMNS:
            row[name] = text
        elif name not in COLUMN_TOPIC and not is_thruster_column(name):
            internals[name] = float(text) if text != "" else None
        elif text == "":
            row[name] = None
        elif name in INTEGER_COLUMNS or (name.startswith("saturated") and is_thruster_column(name)):
            row[name] = int(float(text))
        else:
            row[name] = float(text)
    if "internals" not in row:
        row["internals"] = internals
    return row
