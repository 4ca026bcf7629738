"""Every test's user folders are temporary: nothing a test records lands in the developer's data folder.

The server's default data folder is the platform's (platformdirs: ``$XDG_DATA_HOME/acrov``), and
its configuration file is looked up in ``$XDG_CONFIG_HOME``. Both point into one temporary folder
for the whole session, inherited by every server a test starts in a subprocess, so a test run
neither fills a pilot's recordings nor reads a pilot's settings (nor runs retention over them).
Tests that need their own data folder still pass ``--data-dir`` or ``ACROV_DATA_DIR``.
"""

from __future__ import annotations

import os
import shutil
import tempfile

import pytest

_FOLDERS: list[str] = []


def pytest_configure(config: pytest.Config) -> None:
    root = tempfile.mkdtemp(prefix="acrov-test-home-")
    _FOLDERS.append(root)
    os.environ["XDG_DATA_HOME"] = os.path.join(root, "data")
    os.environ["XDG_CONFIG_HOME"] = os.path.join(root, "config")
    for name in ("ACROV_DATA_DIR", "ACROV_CONFIG"):
        os.environ.pop(name, None)  # a developer's own settings are not the tests'


def pytest_unconfigure(config: pytest.Config) -> None:
    for root in _FOLDERS:
        shutil.rmtree(root, ignore_errors=True)
