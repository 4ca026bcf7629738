"""``acrov report RECORDING [--out DIR] [--pdf]``: the dive report of a recording (docs/recordings.md).

RECORDING is a recording folder, or a run id found in the data folder's ``recordings/``; the
report goes into the recording's own folder (``RECORDING/report/``) unless ``--out`` says
otherwise, so it lives in the data folder with its run, never in the working folder.
Parsing and printing only: the work is in :mod:`acrov_core.reporting.dive_report`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_subparsers", "recording_folder"]


def recording_folder(recording: str) -> Path:
    """The folder ``recording`` names: a path as given, else a run id in the data folder's ``recordings/``.

    A bare name that is no folder here but is a run of the data folder (``ACROV_DATA_DIR``, else the
    platform's user data folder) is that run; anything else is returned as given, for the report
    to say it is not a recording.
    """
    from ..experiments.data_folders import user_data_dir

    path = Path(recording)
    if path.exists() or len(path.parts) != 1:
        return path
    run = user_data_dir() / "recordings" / recording
    return run if run.is_dir() else path


def _cmd_report(args: argparse.Namespace) -> int:
    from ..reporting.dive_report import write_report

    folder = recording_folder(args.recording)
    result = write_report(folder, Path(args.out) if args.out else None, pdf=args.pdf)
    html, pdf = folder / result["html"], (folder / result["pdf"]) if result["pdf"] else None
    print(f"dive report: {html} ({result['images']} images, {result['marks']} marks)" + (f"; {pdf}" if pdf else ""))
    return 0


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("report", help="the dive report of a recording: self-contained HTML (and a PDF)",
                       description="Write report.html (images embedded, opens offline) and, with --pdf, "
                                   "report.pdf for a recording folder (DATA/recordings/<id>), into its report/ "
                                   "folder.")
    p.add_argument("recording", help="the recording folder, or a run id of the data folder's recordings/")
    p.add_argument("--out", default=None, metavar="DIR", help="where to write (default: RECORDING/report)")
    p.add_argument("--pdf", action="store_true", help="also the PDF")
    p.set_defaults(func=_cmd_report)
