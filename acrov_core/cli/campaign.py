"""``acrov campaign run`` and ``acrov campaign report``: robustness campaigns (``docs/campaigns.md``).

Parsing and printing only: the work is in :mod:`acrov_core.campaigns`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UserError

__all__ = ["add_subparsers"]


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number of processes, got {text!r}") from None
    if not 1 <= n <= 1024:
        raise argparse.ArgumentTypeError(f"must be 1 to 1024 processes, got {n}")
    return n


def _cmd_run(args: argparse.Namespace) -> int:
    from ..campaigns import load_spec, run_campaign

    if args.dask is not None and not args.dask.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        raise UserError(f"--dask must be a scheduler address such as tcp://HOST:PORT, got {args.dask!r}")
    spec = load_spec(args.spec, plant=args.plant)
    out = args.out or f"campaigns/results/{spec.name}" + (f"-{Path(args.plant).stem}" if args.plant else "")
    summary = run_campaign(spec, out, workers=args.workers, dask=args.dask, progress=not args.no_progress)
    print(f"campaign {spec.name}: {summary.total} runs, {summary.already_done} were done, ran {summary.ran} "
          f"in {summary.wall_s:.1f} s ({'dask ' + args.dask if args.dask else 'local processes'}); "
          f"rows in {summary.results}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from ..campaigns.report import write_report

    path = write_report(args.dir)
    print(f"wrote {path}")
    return 0


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``campaign run`` and ``campaign report`` on the ``acrov`` parser."""
    campaign = sub.add_parser("campaign", help="robustness campaigns over the plant's uncertainty")
    csub = campaign.add_subparsers(dest="campaign_command", required=True, parser_class=type(campaign))
    run = csub.add_parser("run", help="run (or resume) a campaign, one row per run in DIR/results.csv")
    run.add_argument("spec", help="the campaign's spec file (.toml; see docs/campaigns.md) or the name of a shipped "
                                   "one (thesis-uncertainty, thesis-sobol, bluerov2-uncertainty)")
    run.add_argument("--plant", default=None, metavar="NAME|FILE",
                     help="fly this plant instead of the spec's (e.g. bluerov2-heavy; the parameters are checked "
                          "against it; default folder campaigns/results/NAME-PLANT)")
    run.add_argument("--workers", type=_workers, default=None, help="local processes (default: the cores)")
    run.add_argument("--dask", default=None, metavar="ADDRESS", help="run on a Dask scheduler (tcp://HOST:PORT)")
    run.add_argument("--out", default=None, metavar="DIR",
                     help="results folder (default: campaigns/results/NAME); a rerun resumes it")
    run.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    run.set_defaults(func=_cmd_run)
    report = csub.add_parser("report", help="HTML report and figures of a campaign's results")
    report.add_argument("dir", help="a campaign's results folder")
    report.set_defaults(func=_cmd_report)
