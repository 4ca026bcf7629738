"""What an identification changes in a plant: the recording's plant, and the plant with the estimates written in."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from acrov_core.errors import UserError, describe_error, error_message

if TYPE_CHECKING:
    from acrov_core.experiments.plant_files import PlantSpec

    from .identify import IdentificationResult

__all__ = ["recording_plant", "identified_plant"]


def recording_plant(path: Path) -> str:
    """The plant a recording names: meta.json's, or the plant of metrics.json's scenario, else appendix-e."""
    from acrov_core.experiments.plant_files import DEFAULT_PLANT
    from acrov_core.recording.recordings import read_meta
    from acrov_core.experiments.scenarios import load_scenario

    folder = path if path.is_dir() else path.parent
    plant = read_meta(folder).get("plant")
    if isinstance(plant, str) and plant:
        return plant
    try:
        scenario = json.loads((folder / "metrics.json").read_text()).get("scenario")
    except (OSError, ValueError, AttributeError):
        return DEFAULT_PLANT
    if not isinstance(scenario, str):
        return DEFAULT_PLANT
    try:
        return load_scenario(scenario).plant
    except UserError:
        return DEFAULT_PLANT


def identified_plant(result: "IdentificationResult", plant: "PlantSpec", *, name: str, source: Path) -> "PlantSpec":
    """``plant`` with the identifiable estimates replaced, range-checked (a :class:`UserError` says what is refused)."""
    from pydantic import ValidationError

    from acrov_core.identification.identify import plant_values
    from acrov_core.experiments.plant_files import PlantSpec

    values = plant_values(result, plant)
    try:
        new = plant.with_values(values)
        data = {**new.file_data(), "name": (name or "identified")[:64],
                "description": f"{plant.name} with {', '.join(values) or 'nothing'} identified from {source} "
                               f"(acrov identify)"[:4000]}
        return PlantSpec.model_validate(data)
    except ValidationError as exc:
        problems = "; ".join(describe_error(e) if e.get("loc") else error_message(e) for e in exc.errors())
        raise UserError(f"the identified plant is refused: {problems} (not written)") from None
