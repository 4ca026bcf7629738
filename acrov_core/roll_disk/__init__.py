"""Thesis App. A: roll stabilisation of a four-thruster vehicle with an internal rotating disk.

A second vehicle beside the AC-ROV (which this package leaves unchanged): the AC-ROV's hull
with four thrusters (yaw by 1-2, pitch by 3-4, roll unactuated) and a disk on a fifth motor.

- :mod:`.config`: its parameters (Table A.1 and our decisions, ``docs/roll-disk.md``) and rotor geometry;
- :mod:`.dynamics`: the disturbance torques of A.3.2 and the plant (the project's 6-DOF hull plus
  Yoerger's one-state model for each motor);
- :mod:`.controller`: A.4's nonlinear state feedback, roll compensation and feed-forward;
- :mod:`.scenario`: ``scenarios/roll-disk-*.toml``; :mod:`.runner`: runs and their summary;
  :mod:`.figures`: Figs. A.3-A.7; :mod:`.cli`: ``acrov run roll-disk-N``.
"""

from .config import DISK_INERTIAS_KGM2, RollDiskParams, rotors
from .controller import RollDiskControl, RollDiskController
from .dynamics import RollDiskPlant
from .runner import RollDiskRun, run_roll_disk, run_roll_disk_scenario
from .scenario import RollDiskScenario, is_roll_disk_scenario, load_roll_disk_scenario, roll_disk_scenario_names

__all__ = [
    "DISK_INERTIAS_KGM2",
    "RollDiskParams",
    "rotors",
    "RollDiskControl",
    "RollDiskController",
    "RollDiskPlant",
    "RollDiskRun",
    "run_roll_disk",
    "run_roll_disk_scenario",
    "RollDiskScenario",
    "is_roll_disk_scenario",
    "load_roll_disk_scenario",
    "roll_disk_scenario_names",
]
