"""``afmconfocal confocal``: analyse a confocal x-z(-t) stack frame by frame.

Writes (:func:`afmconfocal.confocal.outputs.write_stack_outputs`) ``DIR/frames.csv``
(columns ``frame, t_s, center_x_m, center_z_m, radius_m,
depth_m, d_over_R, fold_detected, fold_size_m, flags``, then diagnostics; SI
units; with ``--track smooth``, the default in the precise mode, the centre and depth
are the stack-level track and each frame's own fit is in ``*_frame_m`` columns),
``DIR/summary.json`` (axial scale used and self-calibrated, leading
side, counts, and ``fold_size_m``: the first fold's largest size before it is
pulled under the probe, the paper's definition) and overlay images
``DIR/overlay_NNNN.png`` plus ``DIR/overlay.gif`` showing the fitted sphere,
surface and fold. Bad input: one line on stderr
naming the file, exit code 2.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from afmconfocal.io import LoaderError, load_stack
from afmconfocal.io.registry import reference_stack
from afmconfocal.util.atomic import check_out_dir

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "confocal", help="confocal x-z stacks: sphere, depth d, surface, folds per frame",
        description="Fit the probe sphere, the substrate surface, the far-field level, the "
        "indentation depth and folds in every frame of a confocal x-z(-t) stack (ImageJ/OME "
        "TIFF, HDF5, Leica LIF). SI units in files.")
    p.add_argument("stack", type=Path, metavar="STACK")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--radius", type=float, metavar="R",
                   help="known probe radius in m (e.g. 8.5e-6): fixed-radius fit and axial "
                   "self-calibration; default: free radius")
    p.add_argument("--axial-scale", type=float, metavar="S",
                   help="actual/nominal z factor (default 1.642: PDMS n=1.41, NA 0.85, Lyakin)")
    p.add_argument("--mode", choices=("fast", "precise"), default="fast")
    p.add_argument("--track", choices=("none", "smooth", "smooth+folds"), default=None,
                   help="stack-level sphere tracking: 'smooth' reports a robust "
                   "piecewise-linear track of the centre and depth through the per-frame "
                   "fits (per-frame values kept in *_frame_m columns, departing frames "
                   "flagged off_track); 'smooth+folds' also tracks the fold size through each fold "
                   "episode (best on long stacks); default: smooth in the precise mode, none "
                   "in fast")
    p.add_argument("--skin-thickness-um", type=float, metavar="UM",
                   help="unlabelled skin of the PDMS surface in µm (no dye within this "
                   "distance of a face, e.g. 0.2): fold sizes then model a closed slit as "
                   "a dye-free band of two skins ending one skin beyond the slit's tip; "
                   "default: no skin (a dark line closing to a cusp)")
    p.add_argument("--pixel-size-x", type=float, metavar="M", help="lateral pixel size in m")
    p.add_argument("--pixel-size-z", type=float, metavar="M", help="nominal z step in m")
    p.add_argument("--frame-interval", type=float, metavar="S", help="frame interval in s")
    p.add_argument("--reference", type=Path, metavar="STACK",
                   help="pre-contact reference stack (the surface imaged before the probe "
                        "touched), the level the depth is measured from; default: "
                        "STACK's X.reference.tif beside it, if any, else far-field fits")
    p.add_argument("--no-overlay", action="store_true", help="skip the PNG/GIF overlays")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


#: Largest plausible length for --radius and the pixel sizes, m: a larger value is
#: almost surely micrometres typed where metres are meant.
MAX_LENGTH_M = 1e-3
#: A positive --skin-thickness-um below this, µm (1 nm), is metres typed where µm are meant.
MIN_SKIN_UM = 1e-3


def _check_flags(args: argparse.Namespace) -> None:
    """Raise ValueError naming the flag when a number flag is not a plausible SI value."""
    for flag, v, length in (("--radius", args.radius, True),
                            ("--pixel-size-x", args.pixel_size_x, True),
                            ("--pixel-size-z", args.pixel_size_z, True),
                            ("--axial-scale", args.axial_scale, False),
                            ("--frame-interval", args.frame_interval, False)):
        if v is None:
            continue
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{flag} must be > 0, not {v:g}")
        if length and v > MAX_LENGTH_M:
            raise ValueError(f"{flag} {v:g} is in metres ({v:g} m is implausible); for "
                             f"{v:g} µm write {v:g}e-6")
    skin_m(args)


def skin_m(args: argparse.Namespace) -> float | None:
    """``--skin-thickness-um`` in m (None when not given); ValueError naming the flag."""
    from afmconfocal.confocal.pipeline import MAX_SKIN_M  # the analysis' own bound

    v = getattr(args, "skin_thickness_um", None)
    if v is None:
        return None
    max_um = MAX_SKIN_M * 1e6
    if 0.0 < v < MIN_SKIN_UM:  # metres typed where µm are meant
        raise ValueError(f"--skin-thickness-um is in µm ({v:g} µm is implausible); for "
                         f"{v:g} m write {v * 1e6:g}")
    if not (math.isfinite(v) and 0.0 <= v < max_um):
        raise ValueError(f"--skin-thickness-um must be a thickness in µm in "
                         f"[0, {max_um:g}), not {v:g}")
    return v * 1e-6


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from afmconfocal.confocal.outputs import write_stack_outputs
    from afmconfocal.confocal.pipeline import analyse_record

    try:  # the flags and --out before any work
        _check_flags(args)
        check_out_dir(args.out)
    except ValueError as exc:
        print(f"afmconfocal confocal: error: {exc}", file=sys.stderr)
        return 2
    try:
        stack = load_stack(args.stack, pixel_size_x_m=args.pixel_size_x,
                           pixel_size_z_m=args.pixel_size_z, frame_interval_s=args.frame_interval)
        ref_path = args.reference or reference_stack(args.stack)
        reference = None if ref_path is None else load_stack(
            ref_path, pixel_size_x_m=args.pixel_size_x, pixel_size_z_m=args.pixel_size_z)
    except (LoaderError, ImportError) as exc:
        print(f"afmconfocal confocal: error: {exc}", file=sys.stderr)
        return 2

    def progress(it):
        return tqdm(it, total=stack.n_frames, desc=args.stack.name, unit="frame",
                    disable=args.quiet, file=sys.stderr)

    try:
        res = analyse_record(stack, radius=args.radius, axial_scale=args.axial_scale,
                             mode=args.mode, progress=progress, track=args.track,
                             reference=reference, skin_thickness_m=skin_m(args))
    except (ValueError, IndexError, ArithmeticError, MemoryError) as exc:
        # what the checks above did not foresee: still one line naming the file
        print(f"afmconfocal confocal: error: {args.stack}: analysis failed "
              f"({type(exc).__name__}: {exc})", file=sys.stderr)
        return 2
    write_stack_outputs(res, args.out, source=str(args.stack), mode=args.mode, track=args.track,
                        radius=args.radius, overlays=not args.no_overlay,
                        skin_thickness_m=skin_m(args))
    cal = res.calibration
    if cal is not None and cal.mismatch:
        print(f"afmconfocal confocal: warning: {args.stack}: free-radius fits suggest an axial "
              f"scale of {cal.estimated:.3f}, not {cal.assumed:.3f}", file=sys.stderr)
    return 0
