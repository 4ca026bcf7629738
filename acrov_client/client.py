"""A typed client for every endpoint of the operator server, and a telemetry iterator.

>>> with AcrovClient("http://127.0.0.1:8000", token="...") as c:   # doctest: +SKIP
...     c.setpoint(depth_m=0.4)
...     for frame in c.telemetry(rate=10):
...         print(frame["state"]["depth_m"])
"""

from __future__ import annotations

import json
import threading
from typing import Any, Generator, Iterator, Literal, Mapping, TypeVar

import httpx
from pydantic import BaseModel, TypeAdapter
from websockets.sync.client import connect

from acrov_server.web.schemas import (
    AlertOut,
    AlertRecord,
    ConfigOut,
    ControllersOut,
    GainsOut,
    GainsVerdictOut,
    HealthOut,
    LeaseOut,
    ManualOut,
    ModeOut,
    DepthZeroOut,
    Ok,
    PrearmOut,
    RunDetail,
    RunSummary,
    SensorFaultOut,
    SetpointOut,
    SimEventOut,
    SimFaultsCleared,
    SimResetOut,
    TelemetryFrame,
    TrajectoryCreated,
    TrajectoryDetail,
    TrajectoryStarted,
    TrajectorySummary,
)

__all__ = ["AcrovClient", "ApiError", "LeaseKeeper"]

M = TypeVar("M", bound=BaseModel)
Active = Literal["manual", "auto", "trajectory", "surface", "estop"]


class ApiError(Exception):
    """A non-2xx answer: ``status``, the server's ``detail`` (for 422, a list of {loc, msg, type}) and its ``code``."""

    def __init__(self, status: int, detail: Any, body: Mapping[str, Any] | None = None) -> None:
        self.status = status
        self.detail = detail
        self.body = dict(body or {})
        self.code: str | None = self.body.get("code")
        super().__init__(f"HTTP {status}: {self.messages()}")

    def messages(self) -> str:
        if isinstance(self.detail, list):
            return "; ".join(str(d.get("msg", d)) if isinstance(d, dict) else str(d) for d in self.detail)
        return str(self.detail)


def _drop_none(**values: Any) -> dict[str, Any]:
    return {k: v for k, v in values.items() if v is not None}


class AcrovClient:
    """One server. ``token`` is needed for writes; a lease taken with :meth:`acquire_lease` is sent with every write."""

    def __init__(self, base_url: str = "http://127.0.0.1:8000", *, token: str | None = None,
                 timeout_s: float = 10.0) -> None:
        self.base_url = base_url.rstrip("/")
        self.token = token
        self.lease_id: str | None = None
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        # Idle connections are dropped before the server's 5 s keep-alive closes them, so that a
        # request never goes out on a connection the server is closing at that moment.
        self.http = httpx.Client(base_url=self.base_url, headers=headers, timeout=timeout_s,
                                 limits=httpx.Limits(keepalive_expiry=2.0))

    # --- plumbing -----------------------------------------------------------------------
    def close(self) -> None:
        self.http.close()

    def __enter__(self) -> "AcrovClient":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        """Send a request (with the lease header when holding one); raises :class:`ApiError` on non-2xx."""
        headers = dict(kwargs.pop("headers", None) or {})
        if self.lease_id is not None:
            headers.setdefault("X-Lease", self.lease_id)
        response = self.http.request(method, path, headers=headers, **kwargs)
        if response.status_code >= 400:
            try:
                body = response.json()
            except ValueError:
                body = {"detail": response.text}
            raise ApiError(response.status_code, body.get("detail") if isinstance(body, dict) else body,
                           body if isinstance(body, dict) else None)
        return response

    def _get(self, model: type[M], path: str, **kwargs: Any) -> M:
        return model.model_validate(self.request("GET", path, **kwargs).json())

    def _send(self, model: type[M], method: str, path: str, body: Any = None, **kwargs: Any) -> M:
        return model.model_validate(self.request(method, path, json=body, **kwargs).json())

    # --- status -------------------------------------------------------------------------
    def health(self) -> HealthOut:
        return self._get(HealthOut, "/api/health")

    def state(self) -> dict[str, Any]:
        """The latest telemetry frame."""
        result: dict[str, Any] = self.request("GET", "/api/state").json()
        return result

    def alerts(self) -> list[AlertRecord]:
        return TypeAdapter(list[AlertRecord]).validate_python(self.request("GET", "/api/alerts").json())

    def active_alerts(self) -> list[AlertOut]:
        return TypeAdapter(list[AlertOut]).validate_python(self.request("GET", "/api/alerts/active").json())

    def config(self) -> ConfigOut:
        return self._get(ConfigOut, "/api/config")

    # --- modes --------------------------------------------------------------------------
    def mode(self) -> ModeOut:
        return self._get(ModeOut, "/api/mode")

    def set_mode(self, *, active: Active | None = None, auto_depth: bool | None = None,
                 auto_pitch: bool | None = None) -> ModeOut:
        return self._send(ModeOut, "PUT", "/api/mode", _drop_none(active=active, auto_depth=auto_depth,
                                                                   auto_pitch=auto_pitch))

    def setpoint(self, *, depth_m: float | None = None, pitch_rad: float | None = None) -> SetpointOut:
        return self._send(SetpointOut, "PUT", "/api/setpoint", _drop_none(depth_m=depth_m, pitch_rad=pitch_rad))

    def manual(self, *, heave: float = 0.0, pitch: float = 0.0, surge: float = 0.0, sway: float = 0.0,
               yaw: float = 0.0) -> ManualOut:
        return self._send(ManualOut, "POST", "/api/manual",
                          {"heave": heave, "pitch": pitch, "surge": surge, "sway": sway, "yaw": yaw})

    def estop(self) -> ModeOut:
        return self._send(ModeOut, "POST", "/api/estop")

    def rearm(self) -> ModeOut:
        """Leave a latched e-stop: manual, armed, the stick's input discarded."""
        return self.set_mode(active="manual")

    def arm(self, *, force: bool = False) -> ModeOut:
        """Arm once the pre-dive checks pass (409 ``prearm_failed``: ``ApiError.body["checks"]`` says which).

        ``force``: past failed checks, the simulator only (recorded as such).
        """
        return self._send(ModeOut, "POST", "/api/arm", params={"force": "true"} if force else None)

    def prearm(self) -> PrearmOut:
        """Every pre-dive check now (GET /api/prearm)."""
        return self._get(PrearmOut, "/api/prearm")

    def zero_depth(self) -> DepthZeroOut:
        """At the surface, disarmed: the depth read now becomes zero."""
        return self._send(DepthZeroOut, "POST", "/api/depth/zero")

    def disarm(self) -> ModeOut:
        return self._send(ModeOut, "POST", "/api/disarm")

    def surface(self) -> ModeOut:
        return self._send(ModeOut, "POST", "/api/surface")

    # --- controllers and gains ----------------------------------------------------------
    def controllers(self) -> ControllersOut:
        return self._get(ControllersOut, "/api/controllers")

    def switch_controller(self, name: str, gains: Mapping[str, Any] | None = None) -> GainsVerdictOut:
        return self._send(GainsVerdictOut, "PUT", "/api/controller", _drop_none(name=name, gains=gains))

    def patch_gains(self, changes: Mapping[str, Any]) -> GainsVerdictOut:
        return self._send(GainsVerdictOut, "PATCH", "/api/controller/gains", dict(changes))

    def validate_gains(self, changes: Mapping[str, Any]) -> GainsVerdictOut:
        return self._send(GainsVerdictOut, "POST", "/api/controller/gains/validate", dict(changes))

    def revert_gains(self) -> GainsOut:
        return self._send(GainsOut, "POST", "/api/controller/gains/revert")

    def save_gains(self) -> GainsOut:
        return self._send(GainsOut, "POST", "/api/controller/gains/save")

    # --- trajectories -------------------------------------------------------------------
    def upload_trajectory(self, trajectory: Mapping[str, Any] | BaseModel) -> TrajectoryCreated:
        """Upload the core's trajectory schema (a dict or an ``acrov_core.trajectories.Trajectory``)."""
        body = trajectory.model_dump(mode="json") if isinstance(trajectory, BaseModel) else dict(trajectory)
        return self._send(TrajectoryCreated, "POST", "/api/trajectories", body)

    def upload_trajectory_csv(self, text: str, *, name: str = "uploaded") -> TrajectoryCreated:
        response = self.request("POST", "/api/trajectories", content=text.encode(), params={"name": name},
                                headers={"Content-Type": "text/csv"})
        return TrajectoryCreated.model_validate(response.json())

    def dam_scan(self, **params: Any) -> TrajectoryCreated:
        """Generate a dam scan (``acrov_core.trajectories.DamScanParams`` fields: top_m, bottom_m, step_m, ...)."""
        return self._send(TrajectoryCreated, "POST", "/api/trajectories/dam-scan", params)

    def trajectories(self) -> list[TrajectorySummary]:
        data = self.request("GET", "/api/trajectories").json()
        return TypeAdapter(list[TrajectorySummary]).validate_python(data)

    def trajectory(self, id: str) -> TrajectoryDetail:
        return self._get(TrajectoryDetail, f"/api/trajectories/{id}")

    def delete_trajectory(self, id: str) -> Ok:
        """Delete a stored plan (and its file in the server's data folder)."""
        return self._send(Ok, "DELETE", f"/api/trajectories/{id}")

    def start_trajectory(self, id: str) -> TrajectoryStarted:
        return self._send(TrajectoryStarted, "POST", f"/api/trajectories/{id}/start")

    def stop_trajectory(self) -> ModeOut:
        return self._send(ModeOut, "POST", "/api/trajectories/stop")

    # --- simulation ---------------------------------------------------------------------
    def impact(self, force_n: float, *, duration_s: float = 0.3, direction: tuple[float, float, float] = (0, 0, 1),
               lever_arm_m: tuple[float, float, float] = (0, 0, 0), delay_s: float = 0.0) -> SimEventOut:
        return self._send(SimEventOut, "POST", "/api/sim/events",
                          {"kind": "impact", "force_n": force_n, "duration_s": duration_s,
                           "direction": list(direction), "lever_arm_m": list(lever_arm_m), "delay_s": delay_s})

    def buoyancy_change(self, delta_n: float, *, delay_s: float = 0.0) -> SimEventOut:
        return self._send(SimEventOut, "POST", "/api/sim/events",
                          {"kind": "buoyancy", "delta_n": delta_n, "delay_s": delay_s})

    def sensor_fault(self, kind: str, *, duration_s: float | None = None, delay_s: float = 0.0) -> SimEventOut:
        """Inject a sensor fault (``sensor_stuck``, ``sensor_nan``, ``sensor_range``, ``depth_fault``, ``leak``,
        ``link_cut``) to meet its failsafe (docs/failsafes.md); no duration: until :meth:`clear_sensor_faults`."""
        return self._send(SimEventOut, "POST", "/api/sim/events",
                          _drop_none(kind=kind, duration_s=duration_s, delay_s=delay_s))

    def sensor_faults(self) -> list[SensorFaultOut]:
        return [SensorFaultOut.model_validate(f) for f in self.request("GET", "/api/sim/faults").json()]

    def clear_sensor_faults(self) -> int:
        return self._send(SimFaultsCleared, "DELETE", "/api/sim/faults").cleared

    def reset_sim(self, *, seed: int | None = None, controller: str | None = None, default_gains: bool = False,
                  trajectory_id: str | None = None) -> SimResetOut:
        return self._send(SimResetOut, "POST", "/api/sim/reset",
                          _drop_none(seed=seed, controller=controller, default_gains=default_gains,
                                     trajectory_id=trajectory_id))

    # --- lease --------------------------------------------------------------------------
    def acquire_lease(self, client: str, *, force: bool = False) -> LeaseOut:
        """Take the lease (or resume the one this client holds: its id goes in X-Lease)."""
        lease = self._send(LeaseOut, "POST", "/api/lease", {"client": client, "force": force})
        self.lease_id = lease.lease_id
        return lease

    def heartbeat(self) -> LeaseOut:
        return self._send(LeaseOut, "POST", "/api/lease/heartbeat")

    def release_lease(self) -> Ok:
        out = self._send(Ok, "DELETE", "/api/lease")
        self.lease_id = None
        return out

    def keep_lease(self, period_s: float = 2.0) -> "LeaseKeeper":
        """A background heartbeat (use as a context manager)."""
        return LeaseKeeper(self, period_s)

    # --- runs ---------------------------------------------------------------------------
    def runs(self) -> list[RunSummary]:
        return TypeAdapter(list[RunSummary]).validate_python(self.request("GET", "/api/runs").json())

    def run(self, run_id: str, *, since_s: float | None = None, until_s: float | None = None) -> RunDetail:
        return self._get(RunDetail, f"/api/runs/{run_id}", params=_drop_none(since_s=since_s, until_s=until_s))

    def run_csv(self, run_id: str) -> str:
        return self.request("GET", f"/api/runs/{run_id}/telemetry.csv").text

    # --- telemetry ----------------------------------------------------------------------
    def frame(self) -> TelemetryFrame:
        """The latest telemetry frame, typed."""
        return TelemetryFrame.model_validate(self.state())

    def frames(self, *, rate: float | None = None, timeout_s: float = 10.0) -> Iterator[TelemetryFrame]:
        """Frames from /ws/telemetry, typed (the server's own model)."""
        for data in self.telemetry(rate=rate, timeout_s=timeout_s):
            yield TelemetryFrame.model_validate(data)

    def telemetry(self, *, rate: float | None = None, timeout_s: float = 10.0) -> Generator[dict[str, Any], None, None]:
        """Frames from /ws/telemetry as dicts, until the caller stops iterating or the server closes.

        The token goes in the ``Authorization`` header (never in the URL).
        """
        url = self.base_url.replace("http", "ws", 1) + "/ws/telemetry"
        if rate is not None:
            url += f"?rate={rate:g}"
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else None
        with connect(url, open_timeout=timeout_s, close_timeout=2.0, max_size=2**22, additional_headers=headers,
                     proxy=None) as ws:
            while True:
                try:
                    message = ws.recv(timeout=timeout_s)
                except TimeoutError:
                    raise ApiError(504, f"no telemetry for {timeout_s:g} s") from None
                except Exception:  # connection closed (server stopping)
                    return
                yield json.loads(message)


class LeaseKeeper:
    """Sends the lease heartbeat from a thread every ``period_s`` until closed."""

    def __init__(self, client: AcrovClient, period_s: float) -> None:
        self.client = client
        self.period_s = period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="acrov-lease-heartbeat", daemon=True)
        self.errors: list[ApiError] = []

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            try:
                self.client.heartbeat()
            except ApiError as exc:
                self.errors.append(exc)

    def __enter__(self) -> "LeaseKeeper":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
