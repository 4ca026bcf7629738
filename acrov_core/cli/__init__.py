"""The ``acrov`` command line of the core: the parser, its entry point, and the subcommands.

The single ``acrov`` entry point (``acrov_server.cli``) builds this parser and adds
``serve``, so nothing in ``acrov_core`` imports the server. Each module registers its
subcommands and only parses and prints; the work is in the rest of ``acrov_core``:

- :mod:`.run`: ``run``, ``bench``, ``scenarios``;
- :mod:`.analyze`: ``analyze ...``; :mod:`.adaptive`: ``compare``, ``book-example``;
  :mod:`.tune`: ``tune pid``; :mod:`.identify`: ``identify``; :mod:`.calibrate`: ``calibrate``;
  :mod:`.campaign`: ``campaign run``, ``campaign report``;
- :mod:`.arg_types`: the argparse value types; :mod:`.metrics_table`: the metrics table.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, Callable, Sequence

from ..errors import UserError

__all__ = ["build_parser", "main", "Registrar"]

#: A function that adds subcommands to the ``acrov`` parser's ``add_subparsers()`` object
#: (what it returns, such as the parser it added, is ignored).
Registrar = Callable[["argparse._SubParsersAction[Any]"], object]


class _OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage mistake on one line (exit 2), never a traceback."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _core_registrars() -> list[Registrar]:
    # Imported when the parser is built, not with the package: the core's modules import
    # this package for its tables, and a run's worker processes need no parser.
    from .adaptive import add_subparsers as add_adaptive
    from .analyze import add_subparsers as add_analysis
    from .calibrate import add_subparsers as add_calibration
    from .campaign import add_subparsers as add_campaign
    from .identify import add_subparsers as add_identify
    from .report import add_subparsers as add_report
    from .run import add_subparsers as add_run
    from .tune import add_subparsers as add_tuning
    from .retune import add_subparsers as add_retune

    return [add_run, add_analysis, add_adaptive, add_tuning, add_identify, add_retune, add_calibration, add_campaign,
            add_report]


def _version() -> str:
    """The installed distribution's version (pyproject.toml's, the one place it is written)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("acrov")
    except PackageNotFoundError:  # pragma: no cover - a checkout on PYTHONPATH without an install
        return "unknown (not installed)"


def build_parser(extra: Sequence[Registrar] = ()) -> argparse.ArgumentParser:
    """The ``acrov`` parser with the core's subcommands and any ``extra`` ones.

    Parameters
    ----------
    extra : sequence of Registrar
        Functions adding more subcommands (the server's ``serve``), after the core's.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = _OneLineParser(prog="acrov", description="AC-ROV operator assistant")
    parser.add_argument("--version", action="version", version=f"acrov {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)
    for register in [*_core_registrars(), *extra]:
        register(sub)
    return parser


def main(argv: Sequence[str] | None = None, *, extra: Sequence[Registrar] = ()) -> int:
    """Run the CLI; user mistakes print one line and return 2.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).
    extra : sequence of Registrar
        More subcommands (see :func:`build_parser`).

    Returns
    -------
    int
        The exit code: the subcommand's, 2 for a :class:`~acrov_core.errors.UserError`,
        130 on Ctrl-C.
    """
    parser = build_parser(extra)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        sys.stderr.write(f"acrov: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        return 130
