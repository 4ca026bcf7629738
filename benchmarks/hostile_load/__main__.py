"""``python -m benchmarks.hostile_load``: see the package's docstring."""

from __future__ import annotations

from .cli import main

raise SystemExit(main())
