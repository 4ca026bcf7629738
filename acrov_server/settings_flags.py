"""The ``acrov serve`` flags, derived from :class:`~acrov_server.settings.Settings` (one definition of each setting).

Each setting is a flag named after it (``stale_input_s`` -> ``--stale-input-s``) with the field's
description as its help, except a few kept under their short historical names
(:data:`FLAG_NAMES`). Every flag defaults to None (not given), so that the environment and the
configuration file show through; the values are validated by ``Settings`` itself, and a bad one
is named by its flag.
"""

from __future__ import annotations

import argparse
import os
import types
import typing
from pathlib import Path
from typing import Any, Literal

from acrov_core.errors import UserError, error_location, error_message

from .config_file import FILE_ONLY, NOT_SETTINGS, config_path, env_name, read_config
from .settings import Settings

__all__ = ["FLAG_NAMES", "ALIASES", "flag_of", "add_settings_flags", "flag_values", "load_settings"]

#: Settings whose flag is not their name (the flags ``acrov serve`` had before they were derived).
FLAG_NAMES = {"serial_device": "--serial", "serial_baud": "--baud", "thrusters_url": "--thrusters",
              "rate_hz": "--rate", "allowed_hosts": "--allowed-host", "mavlink": "--mavlink",
              "vehicle_url": "--vehicle"}
#: Older spellings still accepted.
ALIASES = {"data_dir": ["--runs"]}
_METAVARS = {"vehicle_url": "URL", "serial_device": "DEV", "thrusters_url": "udp://HOST:PORT", "mavlink": "URL", "allowed_hosts": "NAME",
             "camera_url": "URL", "plant": "NAME|FILE", "foxglove_port": "N"}


def flag_of(field: str) -> str:
    """The flag of a setting."""
    return FLAG_NAMES.get(field, "--" + field.replace("_", "-"))


def _dest(field: str) -> str:
    return f"setting_{field}"


def _strip_optional(annotation: Any) -> Any:
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return annotation


def add_settings_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per setting on ``parser`` (values as text: ``Settings`` parses and checks them)."""
    for name, field in Settings.model_fields.items():
        if name in NOT_SETTINGS or name in FILE_ONLY:
            continue
        kind = _strip_optional(field.annotation)
        default = field.get_default(call_default_factory=False) if field.default_factory is None else None
        shown = "" if default is None or default == () else f" (default {default})"
        if name == "frontend_dir":
            shown = " (default: the installed console)"
        text = (field.description or name).replace("%", "%%") + shown
        names = [flag_of(name), *ALIASES.get(name, [])]
        options: dict[str, Any] = {"dest": _dest(name), "default": None, "help": text,
                                   "metavar": _METAVARS.get(name, name.upper())}
        if kind is bool:
            del options["metavar"]
            parser.add_argument(*names, action=argparse.BooleanOptionalAction, **options)
        elif typing.get_origin(kind) is tuple:
            parser.add_argument(*names, action="append", **{**options, "help": text + " (repeatable)"})
        elif typing.get_origin(kind) is Literal:
            del options["metavar"]
            parser.add_argument(*names, choices=[str(c) for c in typing.get_args(kind)], **options)
        elif kind is Path:
            parser.add_argument(*names, type=Path, **options)
        else:
            parser.add_argument(*names, **options)


def flag_values(args: argparse.Namespace) -> dict[str, object]:
    """The settings given as flags (None: not given), by setting name, for :meth:`Settings.load`."""
    out: dict[str, object] = {}
    for name in Settings.model_fields:
        value = getattr(args, _dest(name), None)
        if isinstance(value, list):
            value = tuple(value)
        out[name] = value
    return out


def load_settings(args: argparse.Namespace) -> tuple[Settings, dict[str, object], Path | None, dict[str, Any]]:
    """The settings, the flags given, the configuration file and its table; a bad value is one line naming it.

    The name is the one the user wrote: the flag, the environment variable, or the file and its key.
    """
    from pydantic import ValidationError

    flags = flag_values(args)
    path = config_path(getattr(args, "config", None))
    data = read_config(path) if path is not None else {}
    try:
        settings = Settings.load(config=path, **flags)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = error_location(err.get("loc", ()), default="settings")
        top = field.split(".")[0].split("[")[0]
        if flags.get(top) is not None:
            name = flag_of(top)
        elif env_name(top) in {k.upper() for k in os.environ}:
            name = env_name(top)
        elif top in data:
            name = f"{path}: {field}"
        else:
            name = field
        raise UserError(f"{name}: {error_message(err)}") from None
    return settings, flags, path, data
