"""run.mcap of server recordings and of ``acrov run --out``, read with the ``mcap`` library; the live Foxglove view.

Counts and schemas are checked against the CSV and events.jsonl of the same run; a SIGKILLed
server's file is read by the stream reader up to its last finished chunk; a client speaking
the Foxglove WebSocket protocol gets the advertisements and the messages.
"""

from __future__ import annotations

import asyncio
import csv
import json
import logging
import struct
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.exceptions import EndOfFile
from mcap.records import Message

from acrov_client import AcrovClient
from acrov_core.experiments.recording_export import export_with_geometry as export_recording
from acrov_core.recording.mcap_file import McapRun
from acrov_core.recording.recordings import load_timeseries, read_mcap
from acrov_core.experiments.runner import build_simulation
from acrov_core.recording.topics import COLUMN_TOPIC, ROW_TOPICS, TOPICS, SceneGeometry
from acrov_core.signals import Wrench
from acrov_server.cli import main as cli_main
from acrov_core.recording.recordings import RECORDING_COLUMNS
from acrov_server.control.recording import Recorder, recording_row
from acrov_server.settings import Settings
from acrov_server.testing import LiveServer, port_is_free, spawn_server

from .conftest import TOKEN, settings_for
from .control.test_recording import telemetry

_ROW_EVERY = {"/vehicle/state", "/reference", "/thrusters", "/controller/estimates", "/tf", "/scene"}


def _csv_rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "telemetry.csv").open() as fh:
        return list(csv.DictReader(fh))


def _events(folder: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (folder / "events.jsonl").read_text().splitlines()]


def _read_with_mcap(path: Path) -> tuple[dict[str, int], dict[str, tuple[str, str, str]], dict[str, Any]]:
    """Per topic: messages counted by iterating, (schema name, schema encoding, message encoding); the summary."""
    counts: dict[str, int] = {}
    kinds: dict[str, tuple[str, str, str]] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None  # a whole file: indexed, with statistics
        stats = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
        last: dict[str, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema is not None
            json.loads(message.data)  # every message is JSON
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            kinds[channel.topic] = (schema.name, schema.encoding, channel.message_encoding)
            assert message.log_time >= last.get(channel.topic, 0)  # each topic in time order
            last[channel.topic] = message.log_time
    assert stats == counts
    return counts, kinds, {"chunks": summary.statistics.chunk_count}


def _messages(path: Path, topic: str) -> list[Any]:
    """The messages of one topic, in the file's order."""
    with path.open("rb") as fh:
        return [message for _, channel, message in make_reader(fh).iter_messages(log_time_order=False)
                if channel.topic == topic]


def _expected_counts(folder: Path) -> dict[str, int]:
    rows = _csv_rows(folder)
    events = _events(folder)
    kinds = [e["kind"] for e in events]
    expected = {topic: len(rows) for topic in _ROW_EVERY}
    expected["/mode"] = 1 + sum(k in ("mode", "arm", "disarm") for k in kinds)  # the start, then each change
    expected["/gains"] = sum(k in ("gains", "gains_revert", "gains_save", "controller") for k in kinds)
    expected["/alerts"] = kinds.count("alert")
    expected["/events"] = len(kinds) - expected["/mode"] + 1 - expected["/gains"] - expected["/alerts"]
    linked = sum(r["link_accepted"] != "" for r in rows)
    if linked:
        expected["/link"] = linked
    return {k: v for k, v in expected.items() if v}


def test_every_column_is_in_exactly_one_row_topic() -> None:
    carried = [c for name in ROW_TOPICS for c in TOPICS[name].columns if c != "t_s"]
    assert sorted(carried) == sorted(c for c in RECORDING_COLUMNS if c not in ("t_s", "internals"))
    assert set(COLUMN_TOPIC) == set(RECORDING_COLUMNS) - {"internals"}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One live server with the Foxglove view: a recording with mode changes, an e-stop, a gain edit; its
    Foxglove port and the frames a Foxglove client got."""
    logging.getLogger("acrov.server").setLevel(logging.ERROR)
    root = tmp_path_factory.mktemp("mcap")
    server = LiveServer(settings_for(root, foxglove_port=0)).start()
    try:
        runtime = server.runtime
        url = runtime.foxglove_url
        assert url is not None and url.startswith("ws://127.0.0.1:")
        with AcrovClient(server.url, token=TOKEN) as c:
            c.acquire_lease("mcap-test")
            c.set_mode(active="auto")
            c.patch_gains({"depth_kp": 6.0})
            sdk_log = _Records()
            logging.getLogger("foxglove").addHandler(sdk_log)
            try:
                got = asyncio.run(_foxglove_client(url))
            finally:
                logging.getLogger("foxglove").removeHandler(sdk_log)
            got["sdk_log"] = sdk_log.records
            c.estop()
            c.rearm()
            c.disarm()
            c.arm()
            c.release_lease()
        assert runtime.supervisor.recorder is not None
        folder = runtime.supervisor.recorder.path
    finally:
        server.stop()
    port = int(url.rsplit(":", 1)[1])
    return {"folder": folder, "foxglove": got, "port": port, "live": runtime.supervisor.live}


class _Records(logging.Handler):
    """The log records it was given (level and logger name)."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.records: list[tuple[str, str]] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append((record.levelname, record.name))


#: Invalid messages the Foxglove client sends first (each is answered with a status message).
JUNK_MESSAGES = 50


async def _foxglove_client(url: str, *, wanted: int = 20, timeout_s: float = 20.0) -> dict[str, Any]:
    """A Foxglove WebSocket client: the server's info, its advertisements, then ``wanted`` messages per topic
    subscribed (``/vehicle/state``, ``/tf``, ``/scene``); it first sends :data:`JUNK_MESSAGES` invalid ones."""
    import websockets
    from websockets.typing import Subprotocol

    # foxglove-sdk 0.30 names the protocol foxglove.sdk.v1 (foxglove.websocket.v1 under its new name,
    # the same messages); Foxglove's app offers both.
    async with websockets.connect(url, subprotocols=[Subprotocol("foxglove.websocket.v1"), Subprotocol("foxglove.sdk.v1")]) as ws:
        out: dict[str, Any] = {"subprotocol": ws.subprotocol, "channels": {}, "messages": {}, "status": 0}
        for _ in range(JUNK_MESSAGES):
            await ws.send("not json")
        channels: dict[int, dict[str, Any]] = {}
        subscribed: dict[int, str] = {}

        async def run() -> None:
            while True:
                raw = await ws.recv()
                if isinstance(raw, str):
                    msg = json.loads(raw)
                    if msg["op"] == "serverInfo":
                        out["server"] = msg
                    elif msg["op"] == "status":
                        out["status"] += 1
                    elif msg["op"] == "advertise":
                        fresh = []
                        for ch in msg["channels"]:
                            channels[ch["id"]] = ch
                            out["channels"][ch["topic"]] = ch
                            if ch["topic"] in ("/vehicle/state", "/tf", "/scene"):
                                sub = len(subscribed) + 1
                                subscribed[sub] = ch["topic"]
                                fresh.append({"id": sub, "channelId": ch["id"]})
                        if fresh:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": fresh}))
                    continue
                opcode, sub_id, log_time = struct.unpack_from("<BIQ", raw)
                assert opcode == 1  # messageData
                topic = subscribed[sub_id]
                out["messages"].setdefault(topic, []).append((log_time, json.loads(raw[13:])))
                if len(subscribed) == 3 and all(len(out["messages"].get(t, [])) >= wanted
                                                for t in subscribed.values()):
                    return

        await asyncio.wait_for(run(), timeout=timeout_s)
        return out


def test_a_server_recording_has_every_topic_with_the_csv_counts_and_schemas(recorded: dict[str, Any]) -> None:
    folder = recorded["folder"]
    counts, kinds, _ = _read_with_mcap(folder / "run.mcap")
    assert counts == _expected_counts(folder)
    assert counts["/alerts"] >= 2 and counts["/gains"] == 1 and counts["/mode"] >= 6  # what the test did
    for topic, (schema, schema_encoding, encoding) in kinds.items():
        assert (schema, schema_encoding, encoding) == (TOPICS[topic].schema_name, "jsonschema", "json")
    assert kinds["/tf"][0] == "foxglove.FrameTransform" and kinds["/scene"][0] == "foxglove.SceneUpdate"
    assert kinds["/alerts"][0] == "foxglove.Log"


def test_the_mcap_rows_are_the_csv_rows_and_give_the_same_metrics(recorded: dict[str, Any]) -> None:
    folder = recorded["folder"]
    content = read_mcap(folder / "run.mcap")
    assert content.complete
    rows = _csv_rows(folder)
    assert len(content.rows) == len(rows)
    for mine, theirs in zip(content.rows, rows):
        assert repr(mine["t_s"]) == theirs["t_s"] and repr(mine["depth_m"]) == theirs["depth_m"]
        assert mine["mode"] == theirs["mode"] and str(mine["driven_depth"]) == theirs["driven_depth"]
        assert mine["internals"] == (json.loads(theirs["internals"]) if theirs["internals"] else {})
    from_csv = load_timeseries(folder)
    from_mcap = load_timeseries(folder / "run.mcap")
    for name in ("t_s", "depth_m", "pitch_meas_rad", "ref_depth_m", "tau_z_n"):
        assert getattr(from_mcap, name).tolist() == getattr(from_csv, name).tolist()
    assert (from_mcap.thrust_n == from_csv.thrust_n).all()
    assert from_mcap.internals.keys() == from_csv.internals.keys()


def test_mode_and_alert_messages_follow_the_events(recorded: dict[str, Any]) -> None:
    folder = recorded["folder"]
    with (folder / "run.mcap").open("rb") as fh:
        by_topic: dict[str, list[dict[str, Any]]] = {}
        for _, channel, message in make_reader(fh).iter_messages(topics=["/mode", "/alerts", "/gains"]):
            by_topic.setdefault(channel.topic, []).append(json.loads(message.data))
    modes = by_topic["/mode"]
    assert modes[0]["event"] == "start" and modes[0]["armed"] is True
    assert [m["event"] for m in modes[1:]] == [e["kind"] for e in _events(folder)
                                               if e["kind"] in ("mode", "arm", "disarm")]
    assert modes[-1]["armed"] is True and any(m["armed"] is False for m in modes)
    assert any(m["active"] == "estop" for m in modes)
    levels = {a["name"]: a["level"] for a in by_topic["/alerts"]}
    assert levels["estop"] == 4  # critical -> error
    assert by_topic["/gains"][0]["changes"] == {"depth_kp": 6.0}


def test_export_rewrites_the_same_topics_from_the_csv(recorded: dict[str, Any], tmp_path: Path, capsys) -> None:
    folder = recorded["folder"]
    out = tmp_path / "again.mcap"
    assert cli_main(["recording", "export", str(folder), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    assert _read_with_mcap(out)[0] == _read_with_mcap(folder / "run.mcap")[0]
    assert cli_main(["recording", "metrics", str(out), "--json"]) == 0
    from_mcap = json.loads(capsys.readouterr().out)
    assert cli_main(["recording", "metrics", str(folder), "--json"]) == 0
    assert from_mcap == json.loads(capsys.readouterr().out)


def test_export_of_a_folder_that_is_not_a_recording_is_one_line(tmp_path: Path, capsys) -> None:
    assert cli_main(["recording", "export", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "not a recording" in err and "\n" not in err
    (tmp_path / "bad.mcap").write_bytes(b"not mcap at all")
    assert cli_main(["recording", "metrics", str(tmp_path / "bad.mcap")]) == 2
    assert "not an MCAP file" in capsys.readouterr().err


def test_a_foxglove_client_gets_the_advertisements_and_the_messages(recorded: dict[str, Any]) -> None:
    got = recorded["foxglove"]
    assert got["subprotocol"] == "foxglove.sdk.v1"
    assert got["server"]["name"] == "AC-ROV"
    advertised = got["channels"]
    assert set(advertised) == set(TOPICS) - {"/link"}  # the simulator has no link
    for topic, ch in advertised.items():
        assert (ch["schemaName"], ch["schemaEncoding"], ch["encoding"]) == (TOPICS[topic].schema_name, "jsonschema",
                                                                          "json")
        assert json.loads(ch["schema"]) == TOPICS[topic].schema
    for topic in ("/vehicle/state", "/tf", "/scene"):
        stamps = [t for t, _ in got["messages"][topic]]
        assert len(stamps) >= 20 and stamps == sorted(stamps)
    state = got["messages"]["/vehicle/state"][-1][1]
    assert {"depth_m", "pitch_rad", "depth_meas_m"} <= set(state)
    assert got["messages"]["/tf"][-1][1]["child_frame_id"] == "base_link"
    assert [e["id"] for e in got["messages"]["/scene"][-1][1]["entities"]] == ["hull", "thrusters", "reference",
                                                                               "surface"]


def test_invalid_foxglove_messages_are_answered_and_not_logged(recorded: dict[str, Any]) -> None:
    # Each logged line would cost the server's interpreter lock (docs/recordings.md, "Attacked").
    got = recorded["foxglove"]
    assert got["status"] >= JUNK_MESSAGES  # the SDK saw them and answered each
    assert got["sdk_log"] == []


def test_the_foxglove_server_and_writer_threads_are_gone_after_stop(recorded: dict[str, Any]) -> None:
    assert not recorded["live"].alive
    assert port_is_free(recorded["port"])


def test_a_non_loopback_foxglove_bind_needs_public_reads(capsys) -> None:
    with pytest.raises(ValueError, match="needs --public-reads"):
        Settings(host="0.0.0.0", foxglove_port=0, token=TOKEN)
    Settings(host="0.0.0.0", foxglove_port=0, public_reads=True, token=TOKEN)  # accepted
    Settings(host="127.0.0.1", foxglove_port=0, token=TOKEN)
    assert cli_main(["serve", "--host", "0.0.0.0", "--foxglove-port", "8765"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--foxglove-port on the non-loopback host 0.0.0.0 needs --public-reads" in err and "\n" not in err


def test_acrov_run_out_writes_an_mcap_that_matches_its_csv(tmp_path: Path, capsys) -> None:
    assert cli_main(["run", "nominal", "--controller", "pid", "--duration", "8", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    folder = tmp_path / "nominal-pid-seed1"
    counts, kinds, _ = _read_with_mcap(folder / "run.mcap")
    rows = (folder / "timeseries.csv").read_text().count("\n") - 1
    assert counts == {**{t: rows for t in _ROW_EVERY}, "/mode": 1}
    assert kinds["/vehicle/state"] == ("acrov.VehicleState", "jsonschema", "json")
    metrics = json.loads((folder / "metrics.json").read_text())
    assert cli_main(["recording", "metrics", str(folder / "run.mcap"), "--json"]) == 0
    from_mcap = json.loads(capsys.readouterr().out)
    for key in ("depth", "pitch", "rms_force_n", "input_noise_n", "saturation_fraction"):
        assert from_mcap[key] == metrics[key]  # full precision in the file: the run's own figures


def test_hardware_link_rows_go_to_link(tmp_path: Path) -> None:
    from acrov_server.backends.link import LinkStats

    sim, _ = build_simulation("nominal", "pid", seed=2)
    rec = Recorder(tmp_path, {"scenario": "nominal", "thrust_limit_n": 1.1, "impacts": []})
    for n in range(12):
        frame = telemetry(sim.step()).model_copy(update={"link": LinkStats(accepted=n, sample_seq=n,
                                                                           sample_time_s=0.1 * n)})
        rec.row(frame)
    rec.close()
    counts, kinds, _ = _read_with_mcap(rec.path / "run.mcap")
    assert counts["/link"] == 12 == counts["/vehicle/state"]
    assert kinds["/link"][0] == "acrov.Link"
    assert [r["packet_seq"] for r in read_mcap(rec.path / "run.mcap").rows] == list(range(12))


def test_a_cut_file_reads_up_to_its_last_finished_chunk(tmp_path: Path) -> None:
    sim, _ = build_simulation("nominal", "pid", seed=2)
    path = tmp_path / "run.mcap"
    run = McapRun(path, meta={"scenario": "nominal"}, geometry=SceneGeometry.default())
    rows = [dict(zip(RECORDING_COLUMNS, recording_row(telemetry(sim.step())))) for _ in range(40)]
    for row in rows[:25]:
        run.row(row)
    run.flush()
    whole = path.stat().st_size
    for row in rows[25:]:
        run.row(row)
    run.flush()
    data = path.read_bytes()
    assert data[whole] == 0x06  # the second chunk's record starts where the first flush ended
    chunk_end = whole + 9 + struct.unpack_from("<Q", data, whole + 1)[0]
    for cut, recovered in ((whole, 25), (whole + 7, 25), ((whole + chunk_end) // 2, 25), (chunk_end - 1, 25),
                           (chunk_end, 40), (len(data), 40)):
        (tmp_path / "cut.mcap").write_bytes(data[:cut])
        content = read_mcap(tmp_path / "cut.mcap")
        assert not content.complete  # no footer: what a killed writer leaves
        assert [r["t_s"] for r in content.rows] == [r["t_s"] for r in rows[:recovered]]
    run.close()
    assert read_mcap(path).complete and len(read_mcap(path).rows) == 40


def test_a_killed_server_leaves_an_mcap_the_stream_reader_reads_to_its_last_second(tmp_path: Path) -> None:
    server = spawn_server(tmp_path, "--time-scale", "1", token=TOKEN)
    try:
        runs = tmp_path / "runs" / "recordings"
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # a guard: the server records about 10 rows a second
            folders = list(runs.iterdir()) if runs.is_dir() else []
            if folders and (folders[0] / "telemetry.csv").read_bytes().count(b"\n") > 40:
                break
            time.sleep(0.1)
        time.sleep(0.5)
    finally:
        server.kill()
    folder = folders[0]
    rows = _csv_rows(folder)
    records: list[Any] = []
    with (folder / "run.mcap").open("rb") as fh:
        try:
            for record in StreamReader(fh).records:
                records.append(record)
        except EndOfFile:  # the tail after the last finished chunk
            pass
    topics = {r.id: r.topic for r in records if type(r).__name__ == "Channel"}
    states = [json.loads(r.data) for r in records if isinstance(r, Message) and topics[r.channel_id] ==
              "/vehicle/state"]
    assert states, "nothing recovered"
    assert [repr(s["t_s"]) for s in states] == [r["t_s"] for r in rows[:len(states)]]  # the CSV's rows, in order
    # A chunk is finished at least every wall second (time scale 1: a vehicle second): the file is behind the CSV
    # (itself flushed every second) by about a second, at most two with the writer's thread late on a busy machine.
    assert states[-1]["t_s"] >= float(rows[-1]["t_s"]) - 2.0
    assert len(read_mcap(folder / "run.mcap").rows) == len(states)


def test_the_foxglove_layout_plots_fields_that_exist() -> None:
    layout = json.loads((Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json").read_text())
    panels = layout["configById"]
    paths = [p["value"] for cfg in panels.values() for p in cfg.get("paths", [])]
    assert len(paths) >= 11
    for value in paths:
        topic, field = value.split(".", 1)
        assert field in TOPICS[topic].columns, value
    shown = {cfg.get("topicToRender") or cfg.get("topicPath") for cfg in panels.values()} - {None}
    assert shown <= set(TOPICS) and {"/alerts", "/mode", "/gains"} <= shown
    three_d = next(cfg for key, cfg in panels.items() if key.startswith("3D!"))
    assert three_d["followTf"] == "base_link" and three_d["topics"]["/scene"]["visible"]


def test_the_bluerov2s_eight_thrusters_are_on_thrusters_and_read_back(tmp_path: Path) -> None:
    """/thrusters follows the geometry: thrusters 1-8 of the BlueROV2 Heavy, in a server recording's run.mcap and
    in acrov run's (write_timeseries), read back as the CSV's eight columns."""
    from acrov_core.recording.mcap_file import write_timeseries
    from acrov_core.recording.topics import thrusters_topic

    sim, _ = build_simulation("bluerov2-nominal", "pid", seed=2)
    geometry = SceneGeometry.of(sim.config.vehicle, sim.config.thrusters)
    rec = Recorder(tmp_path / "server", {"scenario": "bluerov2-nominal", "thrust_limit_n": 51.485, "impacts": []},
                   geometry=geometry)
    for _ in range(12):
        rec.row(telemetry(sim.step(manual=Wrench(60.0, 2.0), horizontal=(20.0, 0.0, 3.0))))
    rec.close()
    schema = thrusters_topic(8).schema["properties"]
    assert schema["thrust8_n"] == {"type": ["number", "null"]} and schema["saturated8"] == {"type": ["integer", "null"]}
    messages = [json.loads(m.data) for m in _messages(rec.path / "run.mcap", "/thrusters")]
    assert len(messages) == 12 and all(f"thrust{i}_cmd_n" in messages[0] for i in range(1, 9))
    from_csv, from_mcap = load_timeseries(rec.path), load_timeseries(rec.path / "run.mcap")
    assert from_csv.thrust_n.shape == (12, 8) and abs(from_csv.thrust_cmd_n[-1, 4:]).min() > 1.0  # the verticals
    for name in ("thrust_n", "thrust_cmd_n", "saturated"):
        assert (getattr(from_mcap, name) == getattr(from_csv, name)).all(), name
    ts = sim.timeseries()
    write_timeseries(tmp_path / "run.mcap", ts, meta={"scenario": "bluerov2-nominal"}, geometry=geometry)
    assert (load_timeseries(tmp_path / "run.mcap").thrust_cmd_n == ts.thrust_cmd_n).all()
    assert set(json.loads(_messages(tmp_path / "run.mcap", "/thrusters")[0].data)) == set(thrusters_topic(8).columns)
