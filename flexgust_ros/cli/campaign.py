"""``flexgust campaign``: load campaigns on Dask (docs/campaigns.md).

Reads and validates the campaign file, checks ``--out`` and connects to the cluster before
anything is computed (each failure: one line, exit status 2), then runs every case not yet done
(:func:`flexgust_ros.campaign.runner.run_campaign`), writes the tables, figures and report, and
prints a summary (or with ``--json`` one JSON document).  Ctrl-C stops the campaign with the
finished cases kept (exit status 130); ``--resume`` completes it.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError
from .validate import integer, path_text

NAME = "campaign"
HELP = ("run a load campaign (design loads, discrete gusts, envelope, Monte Carlo, controller battery) on a "
        "Dask cluster")


def add_parser(sub):
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    p.add_argument("file", metavar="FILE.yaml", help="campaign file (docs/campaigns.md)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="worker processes of the local cluster (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://HOST:8786")
    p.add_argument("--out", metavar="DIR", help="results directory (default: the file's outputs.directory)")
    p.add_argument("--resume", action="store_true", help="keep the finished cases in DIR and run the others")
    p.add_argument("--no-figures", action="store_true", help="tables only (no figures or report)")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    return p


def run(args):
    from ..campaign.report import write_report
    from ..campaign.runner import CampaignInterrupted, check_scheduler_address, run_campaign
    from ..campaign.spec import load_campaign

    campaign = load_campaign(path_text(args.file, "FILE.yaml"))
    workers = None if args.workers is None else integer(args.workers, "--workers", at_least=1, at_most=256,
                                                          what="an integer from 1 to 256")
    if args.scheduler is not None:
        check_scheduler_address(args.scheduler)
    out = Path(path_text(args.out, "--out") if args.out is not None else campaign.outputs.directory)
    try:
        summary = run_campaign(campaign, out, workers=workers, scheduler=args.scheduler, resume=args.resume)
    except CampaignInterrupted as exc:
        print(f"flexgust: {exc}", file=sys.stderr)
        return 130
    files = []
    if not args.no_figures and (campaign.outputs.figures or campaign.outputs.report):
        files = write_report(campaign, out, summary.tables, figures=campaign.outputs.figures,
                             report=campaign.outputs.report)
    doc = {
        "campaign": campaign.name, "out": str(out), "cases": summary.total, "skipped_done": summary.skipped,
        "computed": len(summary.computed), "failed": summary.failed, "workers": summary.workers,
        "wall_s": summary.wall_s,
        "tables": {name: {"file": str(out / f"{name}.parquet"), "rows": t.num_rows} for name, t in summary.tables.items()},
        "files": [str(f) for f in files],
    }
    if args.json:
        return doc
    print(f"campaign {campaign.name!r}: {summary.total} cases, {summary.skipped} already done, "
          f"{len(summary.computed)} computed on {summary.workers} worker(s) in {summary.wall_s:.1f} s")
    for error, n in sorted(summary.failed.items()):
        print(f"  {n} case(s) recorded with {error} (see the status and error columns)")
    for name, t in doc["tables"].items():
        print(f"  {t['file']}: {t['rows']} rows")
    for f in files:
        print(f"  {f}")
    if not summary.tables:
        raise InputError("no case result to tabulate")
    return None
