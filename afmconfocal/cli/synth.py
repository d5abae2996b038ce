"""``afmconfocal synth``: write the deterministic synthetic sample data."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from afmconfocal.synth import GENERATOR_MODULES, SAMPLE_GENERATORS, run_generators


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "synth",
        help="write synthetic instrument files with ground truth (the sample_data/ generators)",
        description="Write deterministic synthetic instrument files, each with a ground-truth "
        "JSON beside it. Generators: " + ", ".join(sorted(GENERATOR_MODULES)) + ".",
    )
    p.add_argument("--out", type=Path, default=Path("sample_data"), help="output folder")
    p.add_argument(
        "--only",
        action="append",
        choices=sorted(GENERATOR_MODULES),
        help="run only this generator (repeatable); default: the sample_data set ("
        + ", ".join(SAMPLE_GENERATORS) + "; 'lateral' writes the hand-made signatures)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from afmconfocal.util.atomic import check_out_dir

    try:
        check_out_dir(args.out)
    except ValueError as exc:
        print(f"afmconfocal synth: error: {exc}", file=sys.stderr)
        return 2
    for path in run_generators(args.out, args.only, args.seed):
        print(path)
    return 0
