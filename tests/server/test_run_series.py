"""Issue 16's server side: a run's replay series (bounded, validated, read off the loop), the camera setting in
``/api/config`` and the pilot-input count of ``/api/health``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import pytest
from pydantic import ValidationError

from acrov_client import AcrovClient
from acrov_server.control.recording import load_timeseries
from acrov_server.settings import Settings
from acrov_server.testing import LiveServer

from .conftest import TOKEN, settings_for, wait_for


@pytest.mark.e2e
def test_a_runs_series_is_its_recorded_rows_thinned_and_validated(shared: LiveServer) -> None:
    with AcrovClient(shared.url, token=TOKEN) as client:
        client.reset_sim(seed=1)
        client.setpoint(depth_m=0.2)
        wait_for(client, lambda f: f["t"] > 6.0)
        with httpx.Client(base_url=shared.url, timeout=20.0) as http:
            health0 = http.get("/api/health").json()["pilot_inputs"]
            for _ in range(3):
                client.manual()
            assert http.get("/api/health").json()["pilot_inputs"] == health0 + 3
            assert http.get("/api/config").json()["camera_url"] is None
            run = next(r for r in http.get("/api/runs").json() if r["active"])
            detail = http.get(f"/api/runs/{run['id']}").json()
            assert set(detail["metrics"]["depth"]) >= {"settling_time_s", "ss_rmse_m"}  # typed: Table 8.3
            body = http.get(f"/api/runs/{run['id']}/series").json()
            t = body["t_s"]
            assert body["id"] == run["id"] and body["rows"] == len(t) > 50
            assert t == sorted(t) and t[0] < 0.5 and t[-1] > 5.0  # the recording's own times
            for name in ("depth_m", "reference_depth_m", "pitch_rad", "roll_rad", "yaw_rad", "thrust5_n",
                         "saturated6"):
                assert len(body[name]) == len(t), name
            # The very rows of telemetry.csv (the controller's view; the commanded vertical thrust).
            ts = load_timeseries(shared.runtime.settings.recordings_path / run["id"])
            k = len(t) // 2
            i = int((ts.t_s == t[k]).nonzero()[0][0])
            assert body["depth_m"][k] == ts.depth_meas_m[i] and body["thrust5_n"][k] == ts.thrust_cmd_n[i, 4]
            assert max(body["reference_depth_m"]) > 0.05  # heading for 20 cm
            thin = http.get(f"/api/runs/{run['id']}/series", params={"max_samples": 10}).json()
            # (The run goes on being recorded meanwhile: more rows, and a newer last one, kept.)
            assert len(thin["t_s"]) <= 10 and thin["rows"] >= body["rows"] and thin["t_s"][-1] >= t[-1]
            window = http.get(f"/api/runs/{run['id']}/series", params={"since_s": 2, "until_s": 4}).json()
            assert window["t_s"] and 2 - 1e-9 <= window["t_s"][0] and window["t_s"][-1] < 4
            bad: list[tuple[dict[str, Any], str]] = [({"max_samples": 5}, "max_samples"), ({"max_samples": 10**6}, "max_samples"),
                   ({"since_s": "nan"}, "since_s"), ({"since_s": 4, "until_s": 2}, "until_s"),
                   ({"since_s": 1e6}, "no rows in the window")]
            for params, what in bad:
                r = http.get(f"/api/runs/{run['id']}/series", params=params)
                assert r.status_code == 422 and r.json()["code"] == "invalid_input", (params, r.text)
                assert what in r.text, (params, r.text)
            r = http.get("/api/runs/no-such-run/series")
            assert r.status_code == 404 and "GET /api/runs" in r.text


def test_the_camera_url_is_a_stream_with_a_host(tmp_path: Path) -> None:
    ok = settings_for(tmp_path, camera_url="http://192.168.2.2:8080/stream")
    assert ok.camera_url == "http://192.168.2.2:8080/stream"
    assert settings_for(tmp_path, camera_url="").camera_url is None
    # Issue 32: anything FFmpeg opens over the network is recorded too (RTSP, MPEG-TS over UDP, ...).
    for good in ("rtsp://cam/stream", "udp://0.0.0.0:5600", "srt://192.168.2.2:9000"):
        assert settings_for(tmp_path, camera_url=good).camera_url == good
    for bad in ("javascript:alert(1)", "http:///nohost", "file:///etc/passwd", "rtsp:///nohost"):
        with pytest.raises(ValidationError, match="not a camera URL with a host"):
            Settings(**{**settings_for(tmp_path).model_dump(exclude={"token_generated"}), "camera_url": bad})
