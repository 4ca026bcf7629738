"""Issue 27: a pilot token is one a client can send, and the presented one is compared byte for byte."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from pydantic import ValidationError

from acrov_server.web.auth import token_matches
from acrov_server.settings import Settings

GOOD = "abcdefghijklmnop-0123"


@pytest.mark.parametrize("token", [" " * 16, "  padded-token-0123  ", "\U0001F600" * 16, "\u00a0" * 16,
                                   "token-with\nnewline-0", "token\twith-tab-000", "caf\u00e9-token-0123456"])
def test_a_token_that_is_not_printable_ascii_without_whitespace_is_refused(token: str) -> None:
    with pytest.raises(ValidationError, match="printable ASCII"):
        Settings(token=token)


def test_every_printable_ascii_character_is_allowed() -> None:
    every = "".join(chr(c) for c in range(0x21, 0x7F))
    assert Settings(token=every).token == every


def test_acrov_serve_with_a_token_of_spaces_says_so_in_one_line_and_exits_2(tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("acrov")
    run = subprocess.run([str(exe), "serve", "--port", "0", "--viser-port", "0", "--runs", str(tmp_path)],
                         env={**os.environ, "ACROV_TOKEN": " " * 20}, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "ACROV_TOKEN" in lines[0] and "printable ASCII" in lines[0], run.stderr


@pytest.mark.parametrize("header", [f"Bearer {GOOD} ", f"Bearer  {GOOD}", f"Bearer {GOOD}\t", f"Bearer {GOOD[:-1]}",
                                    f"Bearer {GOOD}x", f"Bearer {GOOD.upper()}"])
def test_the_presented_token_is_compared_byte_for_byte(header: str) -> None:
    assert token_matches(f"Bearer {GOOD}", GOOD)
    assert not token_matches(header, GOOD)
