"""``acrov service install`` (issue 34): the unit restarts on failure and reads the token from a file only it reads."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from acrov_server.cli import main
from acrov_server.service_unit import unit_text


def test_a_user_unit_and_its_private_token_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    config = tmp_path / "acrov.toml"
    config.write_text("port = 8000\n")
    assert main(["service", "install", "--user", "--config", str(config)]) == 0
    out = capsys.readouterr().out
    unit = (tmp_path / "config" / "systemd" / "user" / "acrov.service").read_text()
    token = tmp_path / "config" / "acrov" / "token"
    assert stat.S_IMODE(token.stat().st_mode) == 0o600 and len(token.read_text().strip()) >= 16
    assert "Restart=on-failure" in unit and "RestartPreventExitStatus=2" in unit
    assert f"Environment=ACROV_TOKEN_FILE={token.resolve()}" in unit
    assert f"serve --config {config.resolve()}" in unit and "WantedBy=default.target" in unit
    assert "systemctl --user daemon-reload" in out and "enable-linger" in out
    first = token.read_text()
    token.chmod(0o644)
    assert main(["service", "install", "--user"]) == 0  # again: the token is kept, its mode tightened
    assert token.read_text() == first and stat.S_IMODE(token.stat().st_mode) == 0o600


def test_a_system_unit_hands_the_token_over_as_a_credential() -> None:
    unit = unit_text(user=False, config=None, token_file=Path("/etc/acrov/token"), run_as="pi")
    assert "LoadCredential=acrov-token:/etc/acrov/token" in unit
    assert "Environment=ACROV_TOKEN_FILE=%d/acrov-token" in unit
    assert "User=pi" in unit and "SupplementaryGroups=dialout" in unit and "WantedBy=multi-user.target" in unit


def test_a_missing_config_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["service", "install", "--user", "--print", "--config", str(tmp_path / "nope.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
