"""``uam-campaign``: fly a campaign of randomized missions (docs/campaigns.md).

    uam-campaign campaigns/mission2_seeds.yaml                  # local process pool, one worker per core
    uam-campaign campaigns/contact_any_surface.yaml --dask local --workers 2
    uam-campaign C.yaml --dask tcp://10.0.0.5:8786              # a running Dask scheduler
    uam-campaign C.yaml --resume                                # after Ctrl-C: only the missing runs
    uam-campaign C.yaml --only 17 --keep all --out out/replay   # one run again, with its log and figures

Exit code: 0 when the campaign's ``pass:`` criteria hold over all its runs, 1 when they do
not (or runs are missing), 2 on a bad campaign file or option, 130 after Ctrl-C (what
finished is on disk; ``--resume`` goes on).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from uam_fc.config import ConfigError

from ..extras import MissingExtra, require

__all__ = ["main", "build_parser"]


def _ids(text: str) -> tuple:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b) + 1) if b else [int(a)])
    return tuple(out)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="uam-campaign", description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("campaign", type=Path, help="campaign YAML (campaigns/*.yaml)")
    ap.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="worker processes (local pool, --dask local); default: the cores (%(default)s)",
    )
    ap.add_argument(
        "--dask",
        default=None,
        metavar="ADDRESS|local",
        help="run on a Dask scheduler at ADDRESS, or on a LocalCluster ('local')",
    )
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: out/campaigns/<name>)")
    ap.add_argument("--resume", action="store_true", help="keep the runs on disk, fly only the missing ones")
    ap.add_argument("--only", type=_ids, default=None, metavar="I,J,K-L", help="fly only these run ids")
    ap.add_argument(
        "--keep",
        default=None,
        metavar="worst:K|all|none",
        help="keep logs and figures of the worst K runs (re-flown at the end), of all, or of none",
    )
    ap.add_argument("--limit", type=int, default=None, metavar="N", help="only the first N runs")
    ap.add_argument("--transport", default=None, choices=("inproc", "mavlink"), help="override the campaign's")
    ap.add_argument("--no-figures", action="store_true", help="no campaign figures")
    ap.add_argument("--quiet", action="store_true", help="no progress line")
    return ap


def main(argv=None) -> int:
    from .driver import CampaignError, CampaignOptions, run_campaign
    from .spec import load_campaign, parse_keep

    args = build_parser().parse_args(argv)
    try:
        if args.workers < 1:
            raise CampaignError("--workers must be >= 1")
        spec = load_campaign(args.campaign)
        require("pyarrow", "uam-campaign (its Parquet results)")
        if args.dask:
            require("distributed", "uam-campaign --dask")
        if spec.engine == "mujoco":
            require("mujoco", f"uam-campaign ({spec.name} flies the mujoco engine)")
        keep = parse_keep(args.keep) if args.keep else None
        out = args.out or Path("out") / "campaigns" / spec.name
        opts = CampaignOptions(
            out_dir=out,
            workers=args.workers,
            dask=args.dask,
            resume=args.resume,
            only=args.only,
            limit=args.limit,
            keep=keep,
            transport=args.transport,
            progress=not args.quiet,
            figures=not args.no_figures,
        )
        summary = run_campaign(spec, opts)
    except MissingExtra as exc:
        print(exc, file=sys.stderr)
        return 2
    except (ConfigError, CampaignError) as exc:
        print(f"uam-campaign: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"uam-campaign: interrupted; the finished runs are in {out} (--resume goes on)", file=sys.stderr)
        return 130
    rate = summary.get("success_rate")
    lo, hi = summary.get("wilson95") or (None, None)
    print(
        f"{summary.get('n_success')}/{summary.get('n')} runs succeeded"
        + (f" ({100 * rate:.1f} %, 95 % interval {100 * lo:.1f}-{100 * hi:.1f} %)" if rate is not None else "")
    )
    for c in summary.get("pass") or []:
        print(f"  {'PASS' if c.get('holds') else 'FAIL'}  {c.get('text')}  (value {c.get('value')})")
    print(f"summary: {out / 'summary.md'}")
    complete = summary.get("campaign", {}).get("complete", False) or args.only is not None or args.limit is not None
    return 0 if summary.get("passed") and complete else 1


if __name__ == "__main__":
    sys.exit(main())
