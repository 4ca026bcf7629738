"""What the examples share: which server to talk to, how to print metrics, how to fail."""

from __future__ import annotations

import argparse
import contextlib
import os
import secrets
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator

import httpx

from acrov_client import AcrovClient, ApiError


def add_server_arguments(p: argparse.ArgumentParser, *, scenario_help: str) -> None:
    p.add_argument("--url", default="http://127.0.0.1:8000")
    p.add_argument("--token", default=None, help="pilot token (default: ACROV_TOKEN)")
    p.add_argument("--spawn", action="store_true", help="start a server in-process instead")
    p.add_argument("--time-scale", type=float, default=20.0, help="with --spawn: vehicle seconds per wall second")
    p.add_argument("--scenario", default="nominal", help=scenario_help)


@contextlib.contextmanager
def server(args: argparse.Namespace) -> Iterator[tuple[str, str]]:
    """(url, token) of the server to use: the given one, or one started here."""
    if not args.spawn:
        token = args.token or os.environ.get("ACROV_TOKEN")
        if not token:
            sys.exit("give the pilot token (--token or ACROV_TOKEN): it is in the URL `acrov serve` printed")
        yield args.url, token
        return
    import logging

    from acrov_server.settings import Settings
    from acrov_server.testing import LiveServer

    logging.getLogger("acrov.server").setLevel(logging.ERROR)

    token = secrets.token_urlsafe(18)
    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(port=0, viser_port=0, time_scale=args.time_scale, data_dir=Path(tmp), token=token,
                            scenario=args.scenario)
        with LiveServer(settings) as live:
            yield live.url, token


def print_metrics(metrics: Any, error: str | None) -> None:
    """A run's metrics (the client's RunMetrics, or its JSON), as `acrov run` prints them."""
    if metrics is None:
        print(f"no metrics: {error}")
        return
    try:
        from acrov_core.experiments.metrics_table import format_metrics
        from acrov_core.experiments.metrics import RunMetrics

        print(format_metrics(RunMetrics.model_validate(metrics)))
    except (ImportError, ValueError):
        import json

        print(json.dumps(metrics, indent=2))


def run(args: argparse.Namespace, fly: Callable[[AcrovClient, argparse.Namespace], int]) -> int:
    """``fly`` against the chosen server; a refusal or an unreachable server is one line, exit 2."""
    try:
        with server(args) as (url, token), AcrovClient(url, token=token) as c:
            return fly(c, args)
    except ApiError as exc:
        print(f"\nserver refused: {exc}", file=sys.stderr)
        return 2
    except (OSError, httpx.TransportError) as exc:
        print(f"\ncannot reach the server at {args.url}: {exc} (is `make run` running?)", file=sys.stderr)
        return 2
