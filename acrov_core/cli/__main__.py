"""``python -m acrov_core.cli``: the core's subcommands (without the server's ``serve``)."""

from __future__ import annotations

from . import main

__all__: list[str] = []

if __name__ == "__main__":
    raise SystemExit(main())
