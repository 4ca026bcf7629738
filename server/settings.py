"""Server settings from the environment (``ACROV_`` prefix) and the ``acrov serve`` flags."""

from __future__ import annotations

import secrets
from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings", "FRONTEND_DIR"]

#: The console's static files, next to the package folder (``server/`` -> repo root).
FRONTEND_DIR = Path(__file__).resolve().parents[1] / "frontend"


class Settings(BaseSettings):
    """Everything the operator server can be told; SI units, wall-clock timeouts."""

    model_config = SettingsConfigDict(env_prefix="ACROV_", extra="ignore")

    host: str = Field("127.0.0.1", description="Bind address (loopback by default)")
    port: int = Field(8000, ge=0, le=65535, description="HTTP port (0: any free port)")
    viser_port: int = Field(8080, ge=0, le=65535, description="3D scene port (0: no scene)")
    backend: Literal["sim"] = Field("sim", description="Vehicle backend (only the simulated AC-ROV for now)")
    rate_hz: float | None = Field(None, gt=0, le=1000, allow_inf_nan=False,
                                  description="Control and sensor rate [Hz] (default: the scenario's, 10 Hz)")
    time_scale: float = Field(1.0, gt=0, le=1000, allow_inf_nan=False,
                              description="Vehicle seconds per wall-clock second")
    scenario: str = Field("nominal", description="Scenario for the simulated vehicle's physics, events and plan")
    seed: int | None = Field(None, ge=0, description="Sensor-noise seed (default: the scenario's)")
    controller: str = Field("pid", description="Controller at start (a saved profile overrides it)")
    token: str = Field(default_factory=lambda: secrets.token_urlsafe(18),
                       description="Pilot token for every write (ACROV_TOKEN); generated when unset")
    token_generated: bool = Field(False, exclude=True)
    reads_need_token: bool = Field(False, description="Also require the token on reads and telemetry")

    # Where things go.
    runs_dir: Path = Field(Path("runs"), description="Root of the recordings and profiles")
    recordings_dir: Path | None = Field(None, description="Recordings (default: RUNS_DIR/recordings)")
    profiles_dir: Path | None = Field(None, description="Saved gain profiles (default: RUNS_DIR/profiles)")
    frontend_dir: Path = Field(FRONTEND_DIR, description="The console's static files, served at /")
    record: bool = Field(True, description="Record every session")
    flush_interval_s: float = Field(1.0, gt=0, le=1.0, description="Recording flush period, wall clock [s]")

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

    # Telemetry.
    telemetry_default_hz: float = Field(20.0, gt=0, le=1000, description="WebSocket rate when ?rate= is absent")
    telemetry_queue: int = Field(16, ge=1, le=10_000, description="Frames queued per client before dropping")
    socket_sndbuf_bytes: int = Field(65536, ge=0, le=1 << 26,
                                     description="Send buffer of each connection (0: the OS autotunes it)")
    scene_hz: float = Field(30.0, ge=1, le=30, description="3D scene feed rate [Hz]")
    max_trajectories: int = Field(64, ge=1, le=10_000, description="Uploaded trajectories kept")

    @property
    def recordings_path(self) -> Path:
        return self.recordings_dir or self.runs_dir / "recordings"

    @property
    def profiles_path(self) -> Path:
        return self.profiles_dir or self.runs_dir / "profiles"

    @classmethod
    def load(cls, **overrides: object) -> "Settings":
        """Settings from the environment with ``overrides`` (CLI flags) on top; notes a generated token."""
        import os

        settings = cls(**{k: v for k, v in overrides.items() if v is not None})
        if "token" not in overrides and not os.environ.get("ACROV_TOKEN"):
            settings = settings.model_copy(update={"token_generated": True})
        return settings
