"""Reading the project's TOML inputs (scenarios, plant files, campaign specs) with one-line errors."""

from __future__ import annotations

import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from acrov_core.errors import UserError

__all__ = ["read_toml", "dotted_keys"]


def read_toml(path: Path, *, what: str = "") -> dict[str, Any]:
    """The table of a TOML file; an unreadable or malformed file is a :class:`UserError` naming it.

    Parameters
    ----------
    path : Path
        The file.
    what : str
        What the file is, for the unreadable case (``"plant file"``: "cannot read plant file").
    """
    try:
        return tomllib.loads(path.read_text())
    except OSError as exc:
        raise UserError(f"{path}: cannot read{' ' + what if what else ''} ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not valid TOML: {exc}") from None


def dotted_keys(table: Mapping[str, Any], *, is_leaf: Callable[[Mapping[str, Any]], bool],
                prefix: str = "") -> dict[str, Any]:
    """Nested TOML tables as one table of dotted keys (``vehicle.damping_heave_nspm``).

    A value that is not a table is a leaf; a table is one when ``is_leaf(table)`` says so
    (a parameter's own table, e.g. ``{low = ..., high = ...}``), else it is descended into.
    """
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and not is_leaf(value):
            out.update(dotted_keys(value, is_leaf=is_leaf, prefix=name + "."))
        else:
            out[name] = value
    return out
