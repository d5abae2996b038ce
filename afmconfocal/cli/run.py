"""``afmconfocal run PIPELINE --out DIR``: run a declarative pipeline (TOML)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run", help="run a pipeline: batch, Prony fit, simulations, report",
        description="Run a pipeline file (TOML; see afmconfocal.workflow.pipeline): analyse a lab "
        "folder, fit the rheology, simulate the scenes the experiments call for (results "
        "stored by scene hash and reused), and write DIR/report/index.html. Ends with a "
        "summary: files, failures, scenes simulated, scenes reused, wall time. Exit status 0 "
        "when everything succeeded, 1 when a file or scene failed, 2 on a bad pipeline file.")
    p.add_argument("pipeline", type=Path, metavar="PIPELINE", help="pipeline file (.toml)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from afmconfocal.workflow.pipeline import run_pipeline

    try:
        s = run_pipeline(args.pipeline, args.out, progress=not args.quiet)
    except ValueError as exc:
        print(f"afmconfocal run: error: {exc}", file=sys.stderr)
        return 2
    print(s.line())
    return 1 if (s.failures or s.scenes_failed) else 0
