"""Reading the project's TOML inputs (scenarios, plant files, campaign specs) with one-line errors."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from .errors import UserError

__all__ = ["read_toml"]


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
