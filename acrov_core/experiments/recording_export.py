"""A recording's MCAP with its own vehicle: the scene geometry of the scenario and plant it names."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from acrov_core.experiments.scenarios import load_scenario
from acrov_core.recording.mcap_file import export_recording
from acrov_core.recording.topics import SceneGeometry

__all__ = ["scenario_geometry", "export_with_geometry"]


def scenario_geometry(meta: Mapping[str, Any]) -> SceneGeometry:
    """The scene geometry of a recording's scenario and plant (the default AC-ROV if they no longer load)."""
    try:
        config = load_scenario(str(meta.get("scenario", "nominal")), plant=meta.get("plant")).config()
    except Exception:  # noqa: BLE001 - a renamed scenario or plant still exports, with the default hull
        return SceneGeometry.default()
    return SceneGeometry.of(config.vehicle, config.thrusters)


def export_with_geometry(path: Path, out: Path | None = None) -> tuple[Path, dict[str, int]]:
    """:func:`~acrov_core.recording.mcap_file.export_recording` with the recording's own scene geometry."""
    return export_recording(path, out, geometry_of=scenario_geometry)
