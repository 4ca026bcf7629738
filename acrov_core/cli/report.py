"""``acrov report RECORDING [--out DIR] [--pdf]``: the dive report of a recording (docs/recordings.md).

Parsing and printing only: the work is in :mod:`acrov_core.reporting.dive_report`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_subparsers"]


def _cmd_report(args: argparse.Namespace) -> int:
    from ..reporting.dive_report import write_report

    folder = Path(args.recording)
    result = write_report(folder, Path(args.out) if args.out else None, pdf=args.pdf)
    html, pdf = folder / result["html"], (folder / result["pdf"]) if result["pdf"] else None
    print(f"dive report: {html} ({result['images']} images, {result['marks']} marks)" + (f"; {pdf}" if pdf else ""))
    return 0


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("report", help="the dive report of a recording: self-contained HTML (and a PDF)",
                       description="Write report.html (images embedded, opens offline) and, with --pdf, "
                                   "report.pdf for a recording folder (runs/recordings/<id>).")
    p.add_argument("recording", help="the recording folder")
    p.add_argument("--out", default=None, metavar="DIR", help="where to write (default: RECORDING/report)")
    p.add_argument("--pdf", action="store_true", help="also the PDF")
    p.set_defaults(func=_cmd_report)
