"""The configuration file (``acrov serve --config acrov.toml``, ``ACROV_CONFIG``): reading, checking, provenance.

Every field of :class:`~acrov_server.settings.Settings` may be a top-level key of the file, with its
name and its unit as in the class (``port = 8000``, ``stale_input_s = 0.5``). The precedence is
flags > environment (``ACROV_*``) > file > defaults. :func:`read_config` checks the file before it
is used (an unknown key is a mistake, not something to ignore); :func:`provenance` says where each
effective value came from (``acrov config show``); :func:`example_config` is the commented file of
every setting at its default (``acrov config example``).
"""

from __future__ import annotations

import difflib
import json
import os
import tomllib
from pathlib import Path
from typing import Any, Mapping

from acrov_core.errors import UserError

from .settings import Settings

__all__ = ["CONFIG_ENV", "config_path", "read_config", "provenance", "example_config", "masked", "env_name",
           "FILE_ONLY", "NOT_SETTINGS"]

#: The environment variable naming the configuration file.
CONFIG_ENV = "ACROV_CONFIG"
#: Fields that are not settings (internal flags).
NOT_SETTINGS = frozenset({"token_generated"})
#: Settings never given as a flag (a token on the command line is visible to every user in ``ps``).
FILE_ONLY = frozenset({"token"})


def env_name(field: str) -> str:
    """The environment variable of a setting (``ACROV_`` and its name in capitals)."""
    return f"ACROV_{field.upper()}"


def config_path(flag: str | None) -> Path | None:
    """The configuration file: ``--config``, else ``$ACROV_CONFIG``, else none."""
    value = flag if flag is not None else os.environ.get(CONFIG_ENV) or None
    return None if value is None else Path(value).expanduser()


def read_config(path: Path) -> dict[str, Any]:
    """The file's table, checked: readable TOML whose keys are all settings.

    Raises
    ------
    UserError
        One line naming the file and what is wrong: unreadable, malformed (with TOML's line and
        column), or a key that is not a setting (with the closest setting's name).
    """
    try:
        text = path.read_text()
    except OSError as exc:
        raise UserError(f"--config {path}: cannot read it ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not valid TOML: {exc}") from None
    known = [f for f in Settings.model_fields if f not in NOT_SETTINGS]
    for key, value in data.items():
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else " (acrov config example lists them)"
            what = "a table" if isinstance(value, dict) else "a key"
            raise UserError(f"{path}: {key}: {what} that is not a setting{hint}")
    return data


def provenance(settings: Settings, *, flags: Mapping[str, object], file: Path | None,
               file_data: Mapping[str, Any], environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """Where each setting's effective value came from: ``flag``, ``env ACROV_X``, ``file PATH`` or ``default``.

    The same order as :meth:`Settings.settings_customise_sources` (flags > environment > file).
    """
    env = {k.upper(): v for k, v in (os.environ if environ is None else environ).items()}
    out: dict[str, str] = {}
    for field in Settings.model_fields:
        if field in NOT_SETTINGS:
            continue
        if flags.get(field) is not None:
            out[field] = "flag"
        elif env_name(field) in env:
            out[field] = f"env {env_name(field)}"
        elif field in file_data:
            out[field] = f"file {file}"
        elif field == "token" and settings.token_file is not None and not settings.token_generated:
            out[field] = f"token_file {settings.token_file}"
        elif field == "token" and settings.token_generated:
            out[field] = "generated"
        else:
            out[field] = "default"
    return out


def masked(token: str) -> str:
    """The token as shown: its length only (never any of its characters)."""
    return f"******** ({len(token)} characters)"


def _toml_value(value: Any) -> str:
    """A value as TOML (paths as strings, tuples as arrays)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, Path):
        return json.dumps(str(value))
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return json.dumps(str(value))


def example_config() -> str:
    """A commented TOML file with every setting: its description, and its default (commented out).

    Settings without a fixed default (the data folder, the generated token) say so. Uncommenting
    a line sets that setting; the file as written changes nothing.
    """
    lines = ["# acrov serve --config THIS_FILE (or ACROV_CONFIG=THIS_FILE): the operator server's settings.",
             "# Precedence: flags > environment (ACROV_<NAME>) > this file > the defaults shown here.",
             "# Units are in the names (SI; _s seconds, _hz hertz, _m metres, _rad radians).",
             "# `acrov config show --config THIS_FILE` prints what is in effect and where each value came from.",
             ""]
    for name, field in Settings.model_fields.items():
        if name in NOT_SETTINGS:
            continue
        lines.append(f"# {field.description or name}")
        if name == "token":
            lines.append("# (prefer token_file or ACROV_TOKEN: this file must then be readable by the server only)")
            lines.append('# token = "at least 16 characters"')
        elif name == "data_dir":
            default_dir = Settings.model_fields[name].get_default(call_default_factory=True)
            lines.append(f"# data_dir = {_toml_value(str(default_dir))}")
        elif field.default is None:
            lines.append(f"# {name} =  (unset by default)")
        else:
            lines.append(f"# {name} = {_toml_value(field.default)}")
        lines.append("")
    return "\n".join(lines)
