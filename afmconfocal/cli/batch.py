"""``afmconfocal batch``: process a lab folder into a table and plots.

Exit status: 0 when every file succeeded, 1 when any failed (its error is in
its row of ``curves.csv``), 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "batch", help="analyse every force file (and confocal stack) in a folder",
        description="Find force files (JPK .jpk-force, maps, QI, text exports) and confocal "
        "stacks under DIR, recognise their kind (friction-loop calibration, lateral test, "
        "normal adhesion, indentation), analyse them and write OUT/curves.csv (one row per "
        "curve, SI units), modulus maps of force maps in OUT/maps/, a PNG per curve in "
        "OUT/plots/ and OUT/summary.json. A bad file gets its error in its "
        "row and the batch goes on. Exit status 0 when all succeeded, 1 when any failed.")
    p.add_argument("dir", type=Path, metavar="DIR", help="folder (recursive) or one file")
    p.add_argument("--out", type=Path, required=True, metavar="OUT", help="output folder")
    p.add_argument("--calibration", type=Path, metavar="CAL.json",
                   help="lateral calibration JSON (default: pooled from the friction-loop "
                   "files found)")
    p.add_argument("--radius", type=float, metavar="R",
                   help="probe radius in m (default: radius_m of a probe.json beside the files)")
    p.add_argument("--lateral-speed", type=float, metavar="V",
                   help="stage speed in m/s for lateral tests without a stage channel")
    p.add_argument("--spring-constant", type=float, metavar="K", help="override, N/m")
    p.add_argument("--sensitivity", type=float, metavar="S", help="override, m/V")
    p.add_argument("--kind", choices=("indentation", "adhesion"),
                   help="analyse every approach/retract curve as this kind (default: "
                   "adhesion when the approach jumps in, else indentation)")
    p.add_argument("--model", default="hertz",
                   choices=("hertz", "sneddon_sphere", "flat_punch"),
                   help="indentation model (default: hertz paraboloid of the probe radius)")
    p.add_argument("--poisson-ratio", type=float, default=0.5, metavar="NU",
                   help="sample Poisson ratio for the indentation fits (default 0.5)")
    p.add_argument("--max-depth", type=float, metavar="D",
                   help="fit indentations up to this depth, m (default: the whole approach)")
    p.add_argument("--skin-thickness-um", type=float, metavar="UM",
                   help="unlabelled skin of the PDMS surface of the confocal stacks in µm "
                   "(e.g. 0.2; as in afmconfocal confocal); default: no skin")
    p.add_argument("--skin-files", default="*", metavar="GLOB",
                   help="stacks the skin applies to (glob on the name relative to DIR; "
                   "default: every stack)")
    p.add_argument("--jobs", type=int, default=None,
                   help="worker processes (default: CPUs, at most 4)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG per curve")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from afmconfocal.cli.confocal import skin_m
    from afmconfocal.workflow.batch import StackOptions, default_jobs, run_batch

    if args.jobs is None:
        args.jobs = default_jobs()
    if not args.dir.exists():
        print(f"afmconfocal batch: error: {args.dir}: no such file or folder", file=sys.stderr)
        return 2
    try:
        confocal = StackOptions(skin_thickness_m=skin_m(args), files=args.skin_files)
        s = run_batch(args.dir, args.out, calibration=args.calibration, radius=args.radius,
                      lateral_speed=args.lateral_speed, jobs=args.jobs, plots=not args.no_plots,
                      progress=not args.quiet, spring_constant=args.spring_constant,
                      sensitivity=args.sensitivity, kind=args.kind,
                      indentation={"model": args.model, "poisson_ratio": args.poisson_ratio,
                                   "max_depth_m": args.max_depth},
                      confocal=confocal)
    except ValueError as exc:
        print(f"afmconfocal batch: error: {exc}", file=sys.stderr)
        return 2
    kinds = ", ".join(f"{v} {k}" for k, v in sorted(s.kinds.items()))
    print(f"{s.files} files, {s.curves} curves ({kinds}); {len(s.failed)} failed; "
          f"{s.wall_time_s:.1f} s → {s.table}")
    for f in s.failed:
        print(f"  failed: {f}", file=sys.stderr)
    for d in s.skipped_outputs:
        print(f"  note: {d} is the output folder of a run; not searched", file=sys.stderr)
    return 1 if s.failed else 0
