"""A camera beside the attack (issue 32): ``acrov camera-test`` recorded by the server, and its figures."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import httpx

from .common import SetupError, _die_with_parent

__all__ = ["start_camera", "camera_figures", "camera_delta", "camera_line"]


def start_camera(spec: str) -> tuple[subprocess.Popen[str], str]:
    """``acrov camera-test`` at WxH@FPS on loop-back; the process and its MJPEG URL."""
    size, _, fps = spec.partition("@")
    exe = Path(sys.executable).with_name("acrov")
    proc = subprocess.Popen([str(exe) if exe.exists() else "acrov", "camera-test", "--port", "0", "--size", size,
                             "--fps", fps or "15"], stdout=subprocess.PIPE, text=True, preexec_fn=_die_with_parent)
    assert proc.stdout is not None
    m = re.search(r"MJPEG (http://\S+/stream)", proc.stdout.readline())
    if not m:
        proc.kill()
        raise SetupError("acrov camera-test did not start")
    return proc, m.group(1)


def camera_figures(url: str) -> dict[str, Any] | None:
    """The camera recorder's figures from GET /api/health (None without a camera)."""
    try:
        figures: dict[str, Any] | None = httpx.get(f"{url}/api/health", timeout=10).json().get("camera")
        return figures
    except (httpx.HTTPError, ValueError):
        return None


def camera_delta(cam0: dict[str, Any] | None, cam1: dict[str, Any] | None, seconds: float) -> dict[str, Any] | None:
    """What the recorder did between two readings ``seconds`` apart."""
    if not cam0 or not cam1:
        return None
    cpu = (cam1.get("reader_cpu_s") or 0.0) - (cam0.get("reader_cpu_s") or 0.0)
    return {"state": cam1["state"], "frames": cam1["frames"] - cam0["frames"],
            "fps": (cam1["frames"] - cam0["frames"]) / seconds, "recorder_cpu_share": cpu / seconds,
            "latency_p50_ms": cam1["latency_p50_ms"], "latency_p99_ms": cam1["latency_p99_ms"],
            "errors": cam1["errors"]}


def camera_line(spec: str, cam: dict[str, Any]) -> str:
    return (f"camera {spec}: {cam['state']}, {cam['frames']} frames recorded in the window ({cam['fps']:.1f} fps); "
            f"the camera thread's CPU {cam['recorder_cpu_share'] * 100:.1f} % of a core; capture-to-recorder "
            f"latency p50 {cam['latency_p50_ms']:.1f} ms, p99 {cam['latency_p99_ms']:.1f} ms; {cam['errors']} errors")
