"""Server settings from the environment (``ACROV_`` prefix) and the ``acrov serve`` flags."""

from __future__ import annotations

import secrets
from contextvars import ContextVar
from importlib.resources import files
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import (
    BaseSettings,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    TomlConfigSettingsSource,
)

from acrov_core.experiments.data_folders import user_data_dir

from .addresses import LOOPBACK_NAMES, is_loopback, parse_endpoint

CheckSetting = Literal["on", "warn", "off"]
#: The pre-dive checks, in the checklist's order; each has its setting ``prearm_<name>``
#: (:mod:`acrov_server.control.prearm` makes them).
PREARM_CHECKS = ("sensor_link", "depth_zero", "attitude", "thrusters", "leak", "gains", "plan", "disk", "clock")

__all__ = ["Settings", "FRONTEND_DIR", "MIN_TOKEN_LENGTH", "CheckSetting", "PREARM_CHECKS"]

#: Shortest pilot token accepted: 16 characters (about 96 bits for a urlsafe token).
MIN_TOKEN_LENGTH = 16

#: The console's static files: package data (``acrov_server/frontend/``), found wherever the package is installed.
FRONTEND_DIR = Path(str(files("acrov_server").joinpath("frontend")))


#: The configuration file being read (set by :meth:`Settings.load`; Settings() alone reads none).
_CONFIG_FILE: ContextVar[Path | None] = ContextVar("acrov_config_file", default=None)


class Settings(BaseSettings):
    """Everything the operator server can be told; SI units, wall-clock timeouts."""

    model_config = SettingsConfigDict(env_prefix="ACROV_", extra="ignore")

    host: str = Field("127.0.0.1", description="Bind address (loopback by default)")
    port: int = Field(8000, ge=0, le=65535, description="HTTP port (0: any free port)")
    viser_port: int = Field(8080, ge=0, le=65535, description="3D scene port (0: no scene)")
    camera_url: str | None = Field(None, max_length=2000,
                                   description="The vehicle camera: an MJPEG stream (http:// or https://), shown "
                                               "under the console's HUD, or any stream FFmpeg opens (rtsp://, "
                                               "udp:// MPEG-TS, srt://); recorded with every run (default: none)")
    camera_late_s: float = Field(1.0, gt=0, le=60, allow_inf_nan=False,
                                 description="No camera frame for this long (wall clock) raises the camera alert [s]")
    foxglove_port: int | None = Field(None, ge=0, le=65535,
                                      description="Live Foxglove WebSocket server's port (unset: none; 0: any free "
                                                  "port); on HOST, which must be loop-back unless public_reads")
    backend: Literal["sim", "hardware", "ardusub"] = Field(
        "sim", description="Vehicle backend: the simulated AC-ROV, the real one on the hardware link, or a vehicle "
                           "under ArduSub (BlueROV2 Heavy) through MAVLink (docs/ardusub.md)")
    vehicle_url: str | None = Field(None, max_length=500,
                                    description="ArduSub backend: the vehicle's MAVLink, in pymavlink's syntax "
                                                "(default udpin:0.0.0.0:14550, BlueOS' routing to the topside)")
    serial_device: str | None = Field(None, description="Hardware backend: the sensor line's serial device")
    serial_baud: int = Field(115200, ge=300, le=4_000_000, description="Hardware backend: the sensor line's baud rate")
    thrusters_url: str | None = Field(None, description="Hardware backend: the power stage, udp://HOST:PORT")
    thrust_ttl_s: float = Field(0.5, gt=0, le=10, allow_inf_nan=False,
                                description="Hardware backend: each thrust packet's time to live, vehicle time; the "
                                            "power stage zeroes its outputs when it runs out [s]")
    link_stuck_s: float = Field(2.0, gt=0, le=60, allow_inf_nan=False,
                                description="Hardware backend: a sensor whose values do not change this long "
                                            "(vehicle time) is stuck [s]")
    start_disarmed: bool = Field(False, description="Start disarmed (the hardware backend always does)")
    rate_hz: float | None = Field(None, gt=0, le=1000, allow_inf_nan=False,
                                  description="Control and sensor rate [Hz] (default: the scenario's, 10 Hz)")
    time_scale: float = Field(1.0, gt=0, le=1000, allow_inf_nan=False,
                              description="Vehicle seconds per wall-clock second")
    scenario: str = Field("nominal", description="Scenario for the simulated vehicle's physics, events and plan")
    plant: str | None = Field(None, description="Plant (a plant name: the data folder's plants/, then the shipped "
                                                "ones; or a plant file) that replaces the scenario's (default: the "
                                                "scenario's)")
    seed: int | None = Field(None, ge=0, description="Sensor-noise seed (default: the scenario's)")
    controller: str = Field("pid", description="Controller at start (a saved profile overrides it)")
    token: str = Field(default_factory=lambda: secrets.token_urlsafe(18),
                       description="Pilot token for every write (ACROV_TOKEN); generated when unset")
    token_generated: bool = Field(False, exclude=True)
    public_reads: bool = Field(False, description="On a non-loopback bind, leave reads, telemetry and the 3D scene "
                                                   "open to the network")
    allowed_hosts: tuple[str, ...] = Field((), description="Host names (besides loopback and the bind address) "
                                                           "that the Host header and WebSocket Origin may carry")

    # Where things go.
    data_dir: Path = Field(default_factory=user_data_dir,
                           description="The data folder: recordings, gain profiles, uploaded trajectories, the user's "
                                       "plants/, scenarios/ and campaigns/ (default: the platform's user data "
                                       "folder, ~/.local/share/acrov)")
    recordings_dir: Path | None = Field(None, description="Recordings (default: DATA_DIR/recordings)")
    profiles_dir: Path | None = Field(None, description="Saved gain profiles (default: DATA_DIR/profiles)")
    frontend_dir: Path = Field(FRONTEND_DIR, description="The console's static files, served at /")
    record: bool = Field(True, description="Record every session")
    flush_interval_s: float = Field(1.0, gt=0, le=1.0, description="Recording flush period, wall clock [s]")
    retention_days: float | None = Field(None, gt=0, allow_inf_nan=False,
                                         description="Delete finished recordings older than this, at start and "
                                                     "at each new run [days] (default: keep all)")
    retention_gb: float | None = Field(None, gt=0, allow_inf_nan=False,
                                       description="Delete the oldest finished recordings, at start and at each "
                                                   "new run, until they take at most this much [GB, 1e9 bytes] "
                                                   "(default: no limit)")
    disk_warn_free_mb: float = Field(1000.0, ge=0, allow_inf_nan=False,
                                     description="Free space on the data folder's disk below which the disk_low alert "
                                                 "is raised [MB, 1e6 bytes]")
    disk_stop_free_mb: float = Field(200.0, ge=0, allow_inf_nan=False,
                                     description="Free space below which recording stops cleanly (the loop goes on) "
                                                 "[MB, 1e6 bytes]")
    token_file: Path | None = Field(None, description="A file holding the pilot token (e.g. a systemd credential); "
                                                      "ACROV_TOKEN wins over it")

    # Safety rules (wall clock unless said otherwise).
    depth_min_m: float = Field(0.0, allow_inf_nan=False, description="Shallowest setpoint [m] (the surface)")
    depth_max_m: float | None = Field(None, allow_inf_nan=False,
                                      description="Deepest setpoint [m] (default: pool bottom less the hull)")
    stale_input_s: float = Field(0.5, gt=0, description="Pilot input older than this goes neutral [s]")
    heartbeat_timeout_s: float = Field(5.0, gt=0, description="Lease holder's heartbeat loss [s]")
    lease_expiry_s: float = Field(30.0, gt=0, description="A lease expires this long after its last heartbeat [s]")
    lease_heartbeat_s: float = Field(10.0, gt=0, description="Heartbeat period a lease holder must keep [s]")
    depth_rate_limit_mps: float = Field(0.1, gt=0, le=1, description="Setpoint slew rate, vehicle time [m/s]")
    depth_acc_limit_mps2: float = Field(0.1, gt=0, le=10, description="Setpoint acceleration bound [m/s^2]")
    pitch_rate_limit_radps: float = Field(0.05, gt=0, le=2, description="Pitch setpoint slew rate [rad/s]")
    pitch_acc_limit_radps2: float = Field(0.05, gt=0, le=10, description="Pitch setpoint acceleration [rad/s^2]")
    surface_rate_mps: float = Field(0.05, gt=0, le=1, description="Controlled ascent rate of POST /api/surface")
    gain_hold_s: float = Field(10.0, gt=0, description="Gains count as good after this long without alert "
                                                       "(vehicle time) [s]")

    # Failsafes (docs/failsafes.md: ArduSub's names where it has the failsafe; ours where it has none).
    fs_pilot_input: Literal["disabled", "warn", "hold", "disarm"] = Field(
        "hold", description="FS_PILOT_INPUT: after a deflected stick went stale, no input for fs_pilot_timeout_s")
    fs_pilot_timeout_s: float = Field(3.0, gt=0, le=60, description="FS_PILOT_TIMEOUT [s], wall clock")
    fs_gcs_enable: Literal["disabled", "warn", "hold", "surface", "disarm"] = Field(
        "hold", description="FS_GCS_ENABLE: the lease holder's heartbeat lost for heartbeat_timeout_s (FS_GCS_TIMEOUT)")
    fs_sensor_timeout_s: float = Field(0.5, gt=0, le=10, description="No valid sensor packet this long: thrusters "
                                                                     "off and disarm [s], wall clock")
    fs_depth_enable: Literal["warn", "manual"] = Field(
        "manual", description="A failed depth sensor (flag, NaN, out of range, stuck, jump): auto depth off, or warn")
    fs_depth_stuck_s: float = Field(2.0, gt=0, le=60, description="A depth repeated exactly this long is stuck [s]")
    fs_leak_enable: Literal["disabled", "warn", "surface"] = Field("surface", description="FS_LEAK_ENABLE")
    fs_lockup_s: float = Field(2.0, gt=0, le=60, description="A loop stall this long raises loop_lockup on "
                                                             "recovery; the thrust packets' time-to-live [s]")
    fs_saturation_s: float = Field(5.0, gt=0, le=600, description="A vertical thruster at its limit this long: "
                                                                 "alert with what to do [s], vehicle time")
    fs_power_stage_timeout_s: float = Field(0.5, gt=0, le=10, description="Thrust packets go out but the power stage "
                                            "has confirmed none for this long (it answered before): alert [s], "
                                            "wall clock")

    # Pre-dive checks (docs/server.md, "Pre-dive checks"): each on (a failure refuses the arm), warn (shown
    # amber, the arm goes on) or off (not made).
    prearm_sensor_link: CheckSetting = Field("on", description="Pre-arm: valid depth and attitude packets for "
                                                               "the last prearm_link_window_s")
    prearm_link_window_s: float = Field(2.0, gt=0, le=60, allow_inf_nan=False,
                                        description="Pre-arm: every sensor packet of this last span of vehicle "
                                                    "time valid [s]")
    prearm_depth_zero: CheckSetting = Field("warn", description="Pre-arm: the depth reads zero at the surface "
                                                                "(within prearm_depth_tolerance_m; POST "
                                                                "/api/depth/zero zeroes it); warn, since a "
                                                                "vehicle re-armed under water reads its depth")
    prearm_depth_tolerance_m: float = Field(0.05, gt=0, le=1, allow_inf_nan=False,
                                            description="Pre-arm: the depth at the surface within this of zero [m]")
    depth_zero_max_m: float = Field(0.5, gt=0, le=10, allow_inf_nan=False,
                                    description="POST /api/depth/zero refuses an offset larger than this: no "
                                                "surface offset, the vehicle is under water [m]")
    prearm_attitude: CheckSetting = Field("warn", description="Pre-arm: level (prearm_level_rad) and still "
                                                              "(prearm_still_radps)")
    prearm_level_rad: float = Field(0.26, gt=0, le=1.6, allow_inf_nan=False,
                                    description="Pre-arm: roll and pitch within this of level [rad]")
    prearm_still_radps: float = Field(0.2, gt=0, le=10, allow_inf_nan=False,
                                      description="Pre-arm: the body rates within this [rad/s]")
    prearm_thrusters: CheckSetting = Field("on", description="Pre-arm: the power stage answers (where the "
                                                             "backend can tell)")
    prearm_leak: CheckSetting = Field("on", description="Pre-arm: the leak sensor is dry")
    prearm_gains: CheckSetting = Field("on", description="Pre-arm: the stability validator does not find the "
                                                         "active controller's gains unstable")
    prearm_plan: CheckSetting = Field("on", description="Pre-arm: the scenario's plan is feasible in this pool "
                                                        "with these thrusters")
    prearm_disk: CheckSetting = Field("on", description="Pre-arm: free space for the recording (above "
                                                        "disk_stop_free_mb; amber below disk_warn_free_mb)")
    prearm_clock: CheckSetting = Field("warn", description="Pre-arm: the wall clock is set (after 2025-01-01)")

    # Advice while flying (docs/server.md, "Advice while flying"): the advisor's thresholds.
    advice_payload_g: float = Field(30.0, gt=0, le=10_000, allow_inf_nan=False,
                                    description="Advise a payload or buoyancy change from this many grams [g]")
    advice_window_s: float = Field(3.0, gt=0.5, le=60, allow_inf_nan=False,
                                   description="The heave balance's window, vehicle time [s]")
    advice_reserve_fraction: float = Field(0.1, gt=0, lt=1, allow_inf_nan=False,
                                           description="Advise when a vertical thruster's reserve is under this "
                                                       "fraction of its limit...")
    advice_reserve_s: float = Field(5.0, gt=0, le=600, allow_inf_nan=False,
                                    description="...for this long, vehicle time [s]")
    advice_noise_factor: float = Field(3.0, gt=1, le=100, allow_inf_nan=False,
                                       description="Advise when the depth's noise exceeds the sensor's datasheet "
                                                   "noise by this factor")
    advice_depth_drift_mps: float = Field(2e-4, gt=0, le=0.1, allow_inf_nan=False,
                                          description="The depth sensor's datasheet drift at rest [m/s]: advise "
                                                      "when the reading drifts faster while the vehicle rests "
                                                      "(default 1.2 cm/min; set it from your sensor's datasheet)")

    # Telemetry.
    telemetry_default_hz: float = Field(20.0, gt=0, le=1000, description="WebSocket rate when ?rate= is absent")
    telemetry_queue: int = Field(16, ge=1, le=10_000, description="Frames queued per client before dropping")
    socket_sndbuf_bytes: int = Field(65536, ge=0, le=1 << 26,
                                     description="Send buffer of each connection (0: the OS autotunes it)")
    scene_hz: float = Field(30.0, ge=1, le=30, description="3D scene feed rate [Hz]")
    max_trajectories: int = Field(64, ge=1, le=10_000, description="Uploaded trajectories kept")
    trajectory_budget_bytes: int = Field(64 * 1024 * 1024, ge=1024, le=1 << 34,
                                         description="Memory for stored trajectories; the least recently used plan "
                                                     "that is not flying is evicted past it [bytes]")
    max_frame_age_s: float = Field(1.0, gt=0, le=10, description="A telemetry frame older than this is skipped, "
                                                                 "never sent to a client that stalled [s]")

    # Isolation of the control loop from the web (docs/server.md, "Threads and processes").
    idle_timeout_s: float = Field(10.0, gt=0, le=3600, description="A connection that sends nothing for this long "
                                                                   "while a request is incomplete is closed [s]")
    request_timeout_s: float = Field(30.0, gt=0, le=3600, description="Longest time for one request's headers and "
                                                                      "body [s]")
    header_timeout_s: float = Field(5.0, gt=0, le=60, description="A request's headers must be complete this long "
                                                                  "after its connection opened (or its previous "
                                                                  "answer ended), else it is closed [s]")
    connections_per_source: int = Field(48, ge=4, le=10_000, description="Open connections from one address "
                                                                          "(docs/server.md, 'Admission')")
    anon_requests_per_source: int = Field(8, ge=1, le=10_000, description="Requests without the pilot token in "
                                                                           "flight from one address")
    anon_sockets_per_source: int = Field(8, ge=1, le=10_000, description="Telemetry WebSockets without the pilot "
                                                                          "token from one address")
    offload_workers: int = Field(1, ge=1, le=8, description="Worker processes for big inputs (parsing, validation, "
                                                            "big answers)")
    offload_queue: int = Field(4, ge=1, le=64, description="Big jobs admitted at once; past it 503 with Retry-After")
    command_queue: int = Field(256, ge=8, le=10_000, description="Commands waiting for the next control period; "
                                                                 "past it 503")

    # MAVLink (docs/mavlink.md): off unless an endpoint is given.
    mavlink: tuple[str, ...] = Field((), description="MAVLink 2 endpoints in pymavlink's syntax: udpout:HOST:PORT "
                                                     "(a ground station listening there), udpin:HOST:PORT, "
                                                     "tcpin:HOST:PORT (listen)")
    mavlink_system_id: int = Field(1, ge=1, le=255, description="The vehicle's MAVLink system id")
    mavlink_component_id: int = Field(1, ge=1, le=255, description="The vehicle's MAVLink component id "
                                                                   "(1: MAV_COMP_ID_AUTOPILOT1)")

    @field_validator("mavlink")
    @classmethod
    def _mavlink_urls(cls, urls: tuple[str, ...]) -> tuple[str, ...]:
        return tuple(str(parse_endpoint(url)) for url in urls)

    @field_validator("camera_url")
    @classmethod
    def _camera_url_is_http(cls, url: str | None) -> str | None:
        if url is None or url == "":
            return None
        from urllib.parse import urlsplit

        parts = urlsplit(url)
        if parts.scheme not in ("http", "https", "rtsp", "rtsps", "udp", "rtp", "srt", "tcp") or not parts.hostname:
            raise ValueError(f"{url!r} is not a camera URL with a host: http(s):// (an MJPEG stream, e.g. "
                             "http://192.168.2.2:8080/stream), rtsp://, udp:// (MPEG-TS, e.g. udp://0.0.0.0:5600), "
                             "rtp://, srt:// or tcp://")
        return url

    @field_validator("token")
    @classmethod
    def _token_sendable(cls, token: str) -> str:
        # A token is sent in an HTTP header and typed or pasted by people: anything but printable
        # ASCII without whitespace is changed on the way (stripped, re-encoded) or cannot be sent.
        bad = next((c for c in token if not ("!" <= c <= "~")), None)
        if bad is not None:
            raise ValueError(f"the pilot token may only have printable ASCII characters without whitespace "
                             f"(! to ~); it has {bad!r} at position {token.index(bad)}; unset ACROV_TOKEN to have "
                             "one generated")
        if len(token) < MIN_TOKEN_LENGTH:
            raise ValueError(f"the pilot token must have at least {MIN_TOKEN_LENGTH} characters (it has "
                             f"{len(token)}); unset ACROV_TOKEN to have one generated")
        return token

    @model_validator(mode="after")
    def _foxglove_needs_public_reads(self) -> "Settings":
        # The Foxglove app cannot send our token: its server is open to whoever reaches it.
        if self.foxglove_port is not None and not self.loopback_only and not self.public_reads:
            raise ValueError(f"--foxglove-port on the non-loopback host {self.host} needs --public-reads (the "
                             "Foxglove app cannot send the pilot token, so its topics are open to the network)")
        return self

    def prearm_settings(self) -> dict[str, CheckSetting]:
        """Each pre-dive check's setting, by the check's name (``prearm_<name>``)."""
        return {name: getattr(self, f"prearm_{name}") for name in PREARM_CHECKS}

    @property
    def loopback_only(self) -> bool:
        """The server listens on this machine only."""
        return is_loopback(self.host)

    @property
    def reads_need_token(self) -> bool:
        """Reads, telemetry and the scene need the token: on a network bind, unless ``public_reads``."""
        return not self.loopback_only and not self.public_reads

    @property
    def scene_host(self) -> str:
        """Where the 3D scene listens: the server's address, or loop-back while reads need the token."""
        return "127.0.0.1" if self.reads_need_token else self.host

    @property
    def host_names(self) -> frozenset[str]:
        """What the ``Host`` header (without port) and a WebSocket ``Origin`` may name."""
        names = set(LOOPBACK_NAMES) | {h.lower() for h in self.allowed_hosts}
        if self.host not in ("0.0.0.0", "::", ""):
            names.add(self.host.lower())
        return frozenset(names)

    @property
    def recordings_path(self) -> Path:
        return self.recordings_dir or self.data_dir / "recordings"

    @property
    def profiles_path(self) -> Path:
        return self.profiles_dir or self.data_dir / "profiles"

    @property
    def trajectories_path(self) -> Path:
        """The uploaded plans, one JSON file each (``acrov_server/jobs/plan_files.py``)."""
        return self.data_dir / "trajectories"

    @classmethod
    def settings_customise_sources(cls, settings_cls: type[BaseSettings], init_settings: PydanticBaseSettingsSource,
                                   env_settings: PydanticBaseSettingsSource,
                                   dotenv_settings: PydanticBaseSettingsSource,
                                   file_secret_settings: PydanticBaseSettingsSource,
                                   ) -> tuple[PydanticBaseSettingsSource, ...]:
        """Flags (the keyword arguments) over the environment over the configuration file over the defaults."""
        path = _CONFIG_FILE.get()
        if path is None:
            return init_settings, env_settings
        return init_settings, env_settings, TomlConfigSettingsSource(settings_cls, toml_file=path)

    @classmethod
    def load(cls, *, config: Path | None = None, **overrides: object) -> "Settings":
        """Settings from the flags (``overrides``, None: not given), the environment and ``config`` (a TOML file).

        Notes a generated token; reads ``token_file`` when no token is given otherwise. The file's
        keys are checked by :func:`acrov_server.config_file.read_config` before this is called.
        """
        import os

        given = {k: v for k, v in overrides.items() if v is not None}
        handle = _CONFIG_FILE.set(config)
        try:
            settings = cls(**given)  # type: ignore[arg-type]
            token_in_file = config is not None and "token" in _toml_keys(config)
            if "token" not in given and not os.environ.get("ACROV_TOKEN") and not token_in_file:
                if settings.token_file is not None:
                    settings = cls(**given, token=_read_token_file(settings.token_file))  # type: ignore[arg-type]
                else:
                    settings = settings.model_copy(update={"token_generated": True})
        finally:
            _CONFIG_FILE.reset(handle)
        return settings


def _toml_keys(path: Path) -> set[str]:
    import tomllib

    return set(tomllib.loads(path.read_text()))


def _read_token_file(path: Path) -> str:
    """The token in ``path`` (its first line, stripped); a :class:`UserError` names the file if it has none."""
    from acrov_core.errors import UserError

    try:
        text = path.read_text()
    except OSError as exc:
        raise UserError(f"token_file: cannot read {path} ({exc.strerror})") from None
    lines = text.strip().splitlines()
    if not lines:
        raise UserError(f"token_file: {path} is empty (write the pilot token on its first line)")
    return lines[0].strip()
