"""Where the scenario, plant and campaign files are found: the shipped ones and the user's.

The shipped files are package data (``acrov_core/data/``, found through :mod:`importlib.resources`, so
an installed wheel has them wherever it is run from); the user's own files live in the data folder
(:func:`user_data_dir`: ``--data-dir``, ``ACROV_DATA_DIR`` or the platform's user data folder) and
are found by path as well.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

__all__ = ["SHIPPED_DATA", "SHIPPED_SCENARIOS", "SHIPPED_CAMPAIGNS", "DATA_DIR_ENV", "user_data_dir",
           "scenario_dir", "scenario_dirs", "scenario_path", "plant_dirs"]

#: The package's data folder. A wheel is installed unpacked, so the resource is a real folder.
SHIPPED_DATA = Path(str(files("acrov_core").joinpath("data")))
#: The scenarios shipped with the package (and their ``plants/``).
SHIPPED_SCENARIOS = SHIPPED_DATA / "scenarios"
#: The campaign specifications shipped with the package.
SHIPPED_CAMPAIGNS = SHIPPED_DATA / "campaigns"
#: The environment variable naming the data folder.
DATA_DIR_ENV = "ACROV_DATA_DIR"


def user_data_dir() -> Path:
    """The data folder: ``$ACROV_DATA_DIR``, else the platform's user data folder.

    On Linux that is ``~/.local/share/acrov`` (``$XDG_DATA_HOME/acrov``). ``acrov serve --data-dir``
    sets ``ACROV_DATA_DIR`` for the process, so that the core's look-ups see the same folder.
    """
    env = os.environ.get(DATA_DIR_ENV)
    if env:
        return Path(env).expanduser()
    from platformdirs import user_data_path

    return user_data_path("acrov", appauthor=False)


def scenario_dir() -> Path:
    """The folder of the shipped scenarios (``ACROV_SCENARIOS`` overrides it)."""
    env = os.environ.get("ACROV_SCENARIOS")
    return Path(env) if env else SHIPPED_SCENARIOS


def scenario_dirs() -> list[Path]:
    """Where scenario names are looked up, first match wins: the data folder's ``scenarios/``, then
    :func:`scenario_dir` (the user's own file of a shipped name shadows the shipped one)."""
    user = user_data_dir() / "scenarios"
    first = scenario_dir()
    return [first] if user.resolve() == first.resolve() else [user, first]


def scenario_path(name: str) -> Path:
    """The file of a scenario name: the first ``NAME.toml`` of :func:`scenario_dirs` (the shipped
    folder's, which may not exist, when none has it)."""
    folders = scenario_dirs()
    for folder in folders:
        path = folder / f"{name}.toml"
        if path.is_file():
            return path
    return folders[-1] / f"{name}.toml"


def plant_dirs() -> list[Path]:
    """Where plant names are looked up: ``$ACROV_PLANTS``, or ``plants/`` beside the scenarios; then the
    data folder's ``plants/``; then the shipped ones."""
    shipped = SHIPPED_SCENARIOS / "plants"
    env = os.environ.get("ACROV_PLANTS")
    first = Path(env) if env else scenario_dir() / "plants"
    out: list[Path] = []
    for folder in (first, user_data_dir() / "plants", shipped):
        if all(folder.resolve() != seen.resolve() for seen in out):
            out.append(folder)
    return out
