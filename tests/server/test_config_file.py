"""The configuration file (issue 34): every setting in it, precedence flags > environment > file > defaults, key by key.

Each setting gets three values different from its default and from each other (:func:`_samples`,
derived from its type and bounds). Through the real command line (``acrov config show --json``):
the file alone sets it; the environment wins over the file; the flag wins over both; and
``config show`` names the source each time. A new setting is covered without editing this test.
"""

from __future__ import annotations

import json
import types
import typing
from pathlib import Path
from typing import Any, Literal

import pytest
from annotated_types import Ge, Gt, Le, Lt
from pydantic.fields import FieldInfo

from acrov_server.cli import main
from acrov_server.config_file import NOT_SETTINGS, env_name, example_config, read_config
from acrov_server.settings import Settings
from acrov_server.settings_flags import flag_of

TOKEN = "config-test-token-0123456789"
SPECIAL: dict[str, tuple[Any, Any, Any]] = {
    "host": ("127.0.0.2", "127.0.0.3", "127.0.0.4"),
    "camera_url": ("http://127.0.0.1:1/file", "http://127.0.0.1:2/env", "http://127.0.0.1:3/flag"),
    "thrusters_url": ("udp://127.0.0.1:5001", "udp://127.0.0.1:5002", "udp://127.0.0.1:5003"),
    "mavlink": (("udpout:127.0.0.1:14551",), ("udpout:127.0.0.1:14552",), ("udpout:127.0.0.1:14553",)),
}


def _strip_optional(annotation: Any) -> Any:
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        return args[0] if len(args) == 1 else annotation
    return annotation


def _bounds(field: FieldInfo) -> tuple[float | None, float | None]:
    lo = hi = None
    for m in field.metadata:
        if isinstance(m, (Ge, Gt)):
            lo = float(m.ge if isinstance(m, Ge) else m.gt)  # type: ignore[arg-type]
        if isinstance(m, (Le, Lt)):
            hi = float(m.le if isinstance(m, Le) else m.lt)  # type: ignore[arg-type]
    return lo, hi


def _samples(name: str, field: FieldInfo) -> tuple[Any, Any, Any]:
    """Three values for the file, the environment and the flag: each differs from the one before it."""
    if name in SPECIAL:
        return SPECIAL[name]
    kind = _strip_optional(field.annotation)
    default = field.get_default(call_default_factory=True)
    if kind is bool:
        return (not default, bool(default), not default)
    if typing.get_origin(kind) is Literal:
        choices = [c for c in typing.get_args(kind) if c != default]
        return (choices[0], default if len(choices) < 2 else choices[1], choices[0])
    if typing.get_origin(kind) is tuple:
        return (("file.example",), ("env.example",), ("flag.example",))
    if kind is Path:
        return (Path("/tmp/acrov-file"), Path("/tmp/acrov-env"), Path("/tmp/acrov-flag"))
    if kind is str:
        return ("from-file", "from-env", "from-flag")
    lo, hi = _bounds(field)
    lo = 0.0 if lo is None else lo
    hi = lo + 100.0 if hi is None else hi
    values = [lo + (hi - lo) * f for f in (0.31, 0.52, 0.73)]
    if kind is int:
        ints = [int(round(v)) for v in values]
        if len(set(ints)) < 3 or default in ints:
            ints = [int(lo) + 1 + i + (1 if int(lo) + 1 + i == default else 0) * 10 for i in (0, 3, 6)]
        return tuple(ints)  # type: ignore[return-value]
    return tuple(round(v, 6) for v in values)  # type: ignore[return-value]


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, (int, float)):
        return repr(value)
    return json.dumps(str(value))


def _env(value: Any) -> str:
    if isinstance(value, (tuple, list)):
        return json.dumps([str(v) for v in value])
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _flag(name: str, value: Any) -> list[str]:
    flag = flag_of(name)
    if isinstance(value, bool):
        return [flag if value else "--no-" + flag[2:]]
    if isinstance(value, (tuple, list)):
        return [a for v in value for a in (flag, str(v))]
    return [flag, str(value)]


def _json_of(value: Any) -> Any:
    if isinstance(value, tuple):
        return [str(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


def _show(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, dict[str, Any]]:
    code = main(["config", "show", "--json", *args])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


SETTINGS = [n for n in Settings.model_fields if n not in NOT_SETTINGS and n != "token"]


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    for key in list(os.environ):
        if key.startswith("ACROV_"):
            monkeypatch.delenv(key)
    monkeypatch.setenv("ACROV_TOKEN", TOKEN)


@pytest.mark.parametrize("name", SETTINGS)
def test_precedence_key_by_key(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                               capsys: pytest.CaptureFixture[str]) -> None:
    in_file, in_env, in_flag = _samples(name, Settings.model_fields[name])
    config = tmp_path / "acrov.toml"
    config.write_text(f"{name} = {_toml(in_file)}\n")
    default = _show(capsys)[name]
    assert default["source"] == "default"
    shown = _show(capsys, "--config", str(config))[name]
    assert shown == {"value": _json_of(in_file), "source": f"file {config}"}
    assert shown["value"] != default["value"]
    monkeypatch.setenv("ACROV_CONFIG", str(config))  # the same file, named by the environment
    assert _show(capsys)[name]["value"] == _json_of(in_file)
    monkeypatch.setenv(env_name(name), _env(in_env))
    shown = _show(capsys)[name]
    assert shown == {"value": _json_of(in_env), "source": f"env {env_name(name)}"}
    shown = _show(capsys, *_flag(name, in_flag))[name]
    assert shown == {"value": _json_of(in_flag), "source": "flag"}


def test_the_token_from_the_file_the_environment_or_a_token_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delenv("ACROV_TOKEN")
    config = tmp_path / "acrov.toml"
    config.write_text('token = "file-token-0123456789abc"\n')
    shown = _show(capsys, "--config", str(config))["token"]
    assert shown == {"value": "******** (24 characters)", "source": f"file {config}"}  # never shown
    secret = tmp_path / "token"
    secret.write_text("token-file-0123456789abcdef\n")
    monkeypatch.setenv("ACROV_TOKEN_FILE", str(secret))
    settings = Settings.load()
    assert settings.token == "token-file-0123456789abcdef" and not settings.token_generated
    assert _show(capsys)["token"]["source"] == f"token_file {secret}"
    monkeypatch.setenv("ACROV_TOKEN", TOKEN)
    assert Settings.load().token == TOKEN  # the environment wins over the token file
    assert "--token" not in [flag_of(n) for n in SETTINGS]  # no token on the command line (ps shows it)...
    with pytest.raises(SystemExit) as exited:  # ... nor an abbreviation of --token-file
        main(["config", "show", "--token", TOKEN])
    assert exited.value.code == 2
    assert "unrecognized arguments: --token" in capsys.readouterr().err


@pytest.mark.parametrize(("text", "expected"), [
    ("prot = 8000\n", "acrov.toml: prot: a key that is not a setting (did you mean 'port'?)"),
    ("[server]\nport = 1\n", "acrov.toml: server: a table that is not a setting"),
    ("[mavlink]\nx = 1\n", "acrov.toml: mavlink: Input should be a valid tuple"),
    ("port = 70000\n", "acrov.toml: port: "),
    ("port = \n", "acrov.toml: not valid TOML"),
    ('backend = "submarine"\n', "acrov.toml: backend: "),
])
def test_a_bad_file_is_one_line_naming_the_key_and_exit_2(text: str, expected: str, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "acrov.toml"
    config.write_text(text)
    for command in (["serve"], ["config", "show"], ["doctor"]):
        code = main([*command, "--config", str(config)])
        err = capsys.readouterr().err
        assert code == 2, (command, err)
        assert expected in err and len(err.strip().splitlines()) == 1, (command, err)


def test_a_bad_value_is_named_by_where_it_came_from(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "show", "--stale-input-s", "-1"]) == 2
    assert capsys.readouterr().err.startswith("acrov: error: --stale-input-s: ")
    monkeypatch.setenv("ACROV_STALE_INPUT_S", "-1")
    assert main(["config", "show"]) == 2
    assert capsys.readouterr().err.startswith("acrov: error: ACROV_STALE_INPUT_S: ")
    assert main(["config", "show", "--config", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read it" in capsys.readouterr().err


def test_the_example_lists_every_setting_and_changes_nothing(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    text = example_config()
    for name in SETTINGS + ["token"]:
        assert f"# {name} =" in text, name
    path = tmp_path / "acrov.toml"
    assert main(["config", "example", str(path)]) == 0
    assert read_config(path) == {}  # all commented out
    assert main(["config", "example", str(path)]) == 2  # not replaced without --force
    capsys.readouterr()
    for line in text.splitlines():  # each line, uncommented, is a valid setting at its default
        if line.startswith("# ") and " = " in line and "(unset by default)" not in line and "token =" not in line:
            one = tmp_path / "one.toml"
            one.write_text(line[2:] + "\n")
            key = line[2:].split(" = ")[0]
            shown = _show(capsys, "--config", str(one))[key]
            assert shown["source"] == f"file {one}", line


def test_every_setting_has_one_flag_with_its_description(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["serve", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    for name in SETTINGS:
        assert flag_of(name) in help_text, name
        first_words = " ".join((Settings.model_fields[name].description or "").split()[:3])
        assert first_words in help_text, name
