"""``afmconfocal virtual``: record fem runs with the virtual lab's instruments."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

#: The instruments (:data:`afmconfocal.virtual.INSTRUMENTS`; listed here so that building
#: the parser does not import the virtual lab).
INSTRUMENTS = ("lateral", "normal", "confocal", "rheometer")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "virtual", help="write the instrument files a lab would have recorded of fem runs",
        description="From finished fem runs (folders with summary.json, history.csv, "
        "result.h5 and the scene: scene.json or the TOML named in summary.json) write a JPK "
        "lateral test, friction-loop calibration files of the same lever on glass, a "
        "confocal x-z-t stack, a normal approach/retract curve and a rheometer sweep into "
        "OUT, each with <file>.truth.json beside it, and OUT/virtual.json. "
        "`afmconfocal batch OUT` then analyses them.")
    p.add_argument("results", type=Path, nargs="+", metavar="RESULT_DIR",
                   help="fem result folder(s)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--snr", type=float, help="confocal bulk SNR (default 8)")
    p.add_argument("--only", action="append", choices=INSTRUMENTS,
                   help="record only this instrument (repeatable; the calibration is "
                   "always written)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from afmconfocal.virtual import MICROSCOPE, ResultError, write_virtual_lab

    microscope = MICROSCOPE if args.snr is None else replace(MICROSCOPE, snr=args.snr)
    try:
        written = write_virtual_lab(args.results, args.out, microscope=microscope,
                                    seed=args.seed, instruments=args.only or INSTRUMENTS)
    except (ResultError, ValueError) as exc:
        print(f"afmconfocal virtual: error: {exc}", file=sys.stderr)
        return 2
    for path in written:
        print(path)
    return 0
