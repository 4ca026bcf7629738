"""Where the scenario and plant files are found: the shipped folders and their overrides."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["SHIPPED_SCENARIOS", "scenario_dir", "plant_dirs"]

#: The scenarios shipped with the project (``scenarios/`` at the repository's root).
SHIPPED_SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def scenario_dir() -> Path:
    """The folder of the shipped scenarios (``ACROV_SCENARIOS`` overrides it)."""
    env = os.environ.get("ACROV_SCENARIOS")
    return Path(env) if env else SHIPPED_SCENARIOS


def plant_dirs() -> list[Path]:
    """Where plant names are looked up: ``$ACROV_PLANTS``, or ``plants/`` beside the scenarios, then the shipped ones."""
    shipped = SHIPPED_SCENARIOS / "plants"
    env = os.environ.get("ACROV_PLANTS")
    first = Path(env) if env else scenario_dir() / "plants"
    return [first] if first.resolve() == shipped.resolve() else [first, shipped]
