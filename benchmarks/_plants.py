"""Shared by the robustness and surfacing studies: a scenario on a changed plant, and a table."""

from __future__ import annotations

from typing import Any, Callable, Sequence

from acrov_core.experiments.scenarios import Scenario

#: (vehicle, thruster, sensor) overrides of a scenario's physics
Plant = tuple[dict[str, Any], dict[str, Any], dict[str, Any]]


def on_plant(scenario: Scenario, plant: Plant) -> Scenario:
    """``scenario`` with its vehicle, thruster and sensor parameters overridden (validated)."""
    vehicle, thrusters, sensors = plant
    return scenario.model_copy(update={
        "vehicle": scenario.vehicle.with_changes(**vehicle),
        "thrusters": scenario.thrusters.model_validate({**scenario.thrusters.model_dump(), **thrusters}),
        "sensors": scenario.sensors.model_validate({**scenario.sensors.model_dump(), **sensors}),
    })


def print_grid(title: str, rows: Sequence[str], columns: Sequence[Any], cell: Callable[[str, Any], str], *,
               column_label: Callable[[Any], str] = str) -> None:
    """One table: ``cell(row, column)`` under ``column_label(column)``, right-aligned."""
    width = max(8, *(len(column_label(c)) + 2 for c in columns))
    first = max(len(r) for r in rows) + 2
    print(title)
    print(" " * first + "".join(f"{column_label(c):>{width}s}" for c in columns))
    for row in rows:
        print(f"{row:{first}s}" + "".join(f"{cell(row, c):>{width}s}" for c in columns))
