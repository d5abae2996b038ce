"""``afmconfocal prony``: fit a Prony series to rheology (``fit``) or show a fit (``show``).

Bad input gives a one-line error on stderr naming the file and the problem, exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

__all__ = ["register", "run_fit", "run_show"]


def _modes(text: str) -> int | str:
    if text == "auto":
        return "auto"
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--modes must be 'auto' or an integer, not {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError("--modes must be >= 0")
    return n


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``prony`` subcommand with its ``fit`` and ``show`` sub-subcommands."""
    p = sub.add_parser(
        "prony",
        help="fit Prony series to G'(ω), G''(ω) or G(t) rheology tables",
        description="Non-negative Prony-series fits of shear rheology by variable projection "
        "(NNLS moduli, bounded ln τ), with uncertainty bands and extrapolation warnings.",
    )
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])
    ps = p.add_subparsers(dest="prony_command", metavar="ACTION")
    f = ps.add_parser("fit", help="fit a rheology table", description="Fit FILE (CSV/TSV of "
                      "ω, G', G'' or t, G(t); pyvisco master curves) and write the result.")
    f.add_argument("file", type=Path, help="rheology table")
    f.add_argument("--modes", type=_modes, default="auto", help="auto (default) or N")
    f.add_argument("--criterion", choices=["bic", "aic", "noise"], default="bic",
                   help="how --modes auto picks N (default bic)")
    f.add_argument("--noise", type=float, default=None,
                   help="relative noise level for --criterion noise (e.g. 0.02)")
    f.add_argument("--weights", choices=["relative", "sigma"], default="relative")
    f.add_argument("--no-plateau", action="store_true", help="force G_inf = 0 (liquid)")
    f.add_argument("--tau-range", type=float, nargs=2, metavar=("MIN_S", "MAX_S"),
                   help="override the identifiable τ window")
    f.add_argument("--modulus-unit", choices=["Pa", "kPa", "MPa", "GPa"])
    f.add_argument("--frequency-unit", choices=["rad/s", "Hz"])
    f.add_argument("--time-unit", choices=["s", "ms", "min"])
    f.add_argument("--json", action="store_true", help="print the result object to stdout")
    f.add_argument("--out", type=Path, help="write the result / material JSON here")
    f.add_argument("--csv", type=Path, help="write the mode table (CSV) here")
    f.add_argument("--abaqus", type=Path, help="write *VISCOELASTIC, TIME=PRONY lines here")
    f.add_argument("--plot", type=Path, help="write a figure (data, fit, band, residuals)")
    f.add_argument("--seed", type=int, default=0)
    f.set_defaults(func=run_fit)
    s = ps.add_parser("show", help="tabulate (and plot) an existing fit JSON")
    s.add_argument("file", type=Path, help="fit JSON written by 'prony fit --out'")
    s.add_argument("--plot", type=Path, help="write a figure")
    s.set_defaults(func=run_show)


def _fail(msg: str) -> int:
    print(f"afmconfocal prony: error: {msg}", file=sys.stderr)
    return 2


def _table(obj: dict) -> str:
    lines = [f"G_inf = {obj['G_inf_Pa']:.6g} Pa    G0 = {obj.get('G0_Pa', float('nan')):.6g} Pa"
             f"    N = {len(obj['modes'])}"]
    if obj.get("G0_95_Pa"):
        lo, hi = obj["G0_95_Pa"]
        lines[0] += f"    G0 95 %: {lo:.4g}-{hi:.4g} Pa"
    lines.append(f"{'i':>3} {'tau_s':>12} {'G_Pa':>12} {'g':>10}")
    for i, m in enumerate(obj["modes"], 1):
        lines.append(f"{i:>3} {m['tau_s']:>12.5g} {m['G_Pa']:>12.5g} {m.get('g', 0.0):>10.4g}")
    stats = {k: v for k, v in obj.items() if k.startswith("rms_rel_") and v is not None}
    if stats:
        lines.append("RMS relative residual: " + ", ".join(
            f"{k[8:]} {100 * v:.3g} %" for k, v in stats.items()))
    for w in obj.get("warnings", []):
        lines.append(f"warning: {w}")
    for n in obj.get("notes", []):
        lines.append(f"note: {n}")
    return "\n".join(lines)


def run_fit(args: argparse.Namespace) -> int:
    """Run ``prony fit``."""
    from afmconfocal.rheology import PronyFitError, RheologyTableError
    from afmconfocal.rheology.workflow import fit_file, write_fit
    from afmconfocal.util.atomic import check_out_file

    try:  # every output before any work; none may be the input table
        for flag in ("out", "csv", "abaqus", "plot"):
            if getattr(args, flag) is not None:
                check_out_file(getattr(args, flag), f"--{flag}", inputs=[args.file])
    except ValueError as exc:
        return _fail(str(exc))
    try:
        fit, obj = fit_file(args.file, modulus_unit=args.modulus_unit,
                            frequency_unit=args.frequency_unit, time_unit=args.time_unit,
                            modes=args.modes, criterion=args.criterion, noise_rel=args.noise,
                            weights=args.weights, plateau=not args.no_plateau,
                            tau_bounds_s=tuple(args.tau_range) if args.tau_range else None,
                            seed=args.seed)
    except (RheologyTableError, PronyFitError) as exc:
        return _fail(str(exc))
    try:
        write_fit(fit, obj, json_path=args.out, csv=args.csv, abaqus=args.abaqus,
                  plot=args.plot, title=str(args.file))
    except OSError as exc:
        return _fail(f"{exc.filename}: cannot write ({exc.strerror})")
    if args.json:
        print(json.dumps(obj, indent=2))
        for w in fit.warnings:
            print(f"warning: {w}", file=sys.stderr)
    else:
        print(_table(obj))
    return 0


def run_show(args: argparse.Namespace) -> int:
    """Run ``prony show``."""
    import numpy as np

    from afmconfocal.rheology.export import load_material, read_fit_json
    from afmconfocal.util.atomic import check_out_file

    try:
        if args.plot is not None:
            check_out_file(args.plot, "--plot", inputs=[args.file])
        obj = read_fit_json(args.file)
        series = load_material(args.file)
    except ValueError as exc:
        return _fail(str(exc))
    print(_table(obj))
    if args.plot:
        from afmconfocal.rheology.plot import plot_prony

        cov = np.asarray(obj.get("covariance", {}).get("matrix", []), dtype=float)
        if cov.size and cov.shape[0] != len(obj.get("covariance", {}).get("names", [])):
            cov = np.zeros((0, 0))
        try:
            plot_prony(series, cov, obj.get("data"), args.plot, title=str(args.file))
        except OSError as exc:
            return _fail(f"{exc.filename}: cannot write ({exc.strerror})")
    return 0
