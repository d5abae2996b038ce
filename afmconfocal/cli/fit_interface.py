"""``afmconfocal fit-interface``: fit σ_max and δ_f of the interface to lateral tests."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fit-interface", help="fit the cohesive interface (σ_max, δ_f) to lateral tests",
        description="Fit the interface strength σ_max and final separation δ_f of the "
        "simulation to analysed lateral tests (F_L(x) to the peak, F_peak, x_peak, the fold "
        "at the peak from a confocal stack of the same test) and the pull-off's W_ad, by a "
        "surrogate-assisted search whose every evaluation is a scene in the store. SOURCE "
        "is a pipeline TOML (its [fit_interface] table and data folder), a lab folder "
        "(analysed by the batch) or a measurements.json. Writes OUT/fit_interface.json, "
        "OUT/fit_interface.html, the misfit map and the best fit; a killed fit resumes "
        "from OUT/store when run again.")
    p.add_argument("source", type=Path, metavar="PIPELINE_OR_DIR")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--level", help="accuracy level of the scenes (default: the pipeline's, "
                   "else fast)")
    p.add_argument("--budget", type=int, metavar="N", help="simulations at most (default 40)")
    p.add_argument("--jobs", type=int, help="worker processes for the scenes")
    p.add_argument("--seed", type=int, help="seed of the design (default 0)")
    p.add_argument("--sigma-max", type=float, nargs=2, metavar=("LO", "HI"),
                   help="search range of σ_max, Pa (default 1e3 20e3)")
    p.add_argument("--delta-f", type=float, nargs=2, metavar=("LO", "HI"),
                   help="search range of δ_f, m (default 0.5e-6 5e-6)")
    p.add_argument("--simulator", choices=("fem", "standin"),
                   help="fem (default) or the analytic stand-in (to try the fit in seconds)")
    p.add_argument("--store", type=Path, help="scene store (default OUT/store)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from afmconfocal.fit import fit_interface
    from afmconfocal.util.atomic import check_out_dir

    check_out_dir(args.out)
    override = {"level": args.level, "budget": args.budget, "jobs": args.jobs,
                "seed": args.seed, "sigma_max": args.sigma_max, "delta_f": args.delta_f,
                "simulator": args.simulator}
    try:
        res = fit_interface(args.source, args.out, store=args.store, override=override)
    except ValueError as exc:
        print(f"afmconfocal fit-interface: error: {exc}", file=sys.stderr)
        return 2
    b = res.best
    print(f"best σ_max {b.sigma_max_Pa / 1e3:.4g} kPa, δ_f {b.delta_f_m * 1e6:.4g} µm, "
          f"W_ad {b.W_ad_J_m2 * 1e3:.4g} mJ/m² (misfit {b.misfit:.3g}); "
          f"{res.simulations} simulations ({res.simulated} run now)")
    for s in res.statements:
        print(f"  {s}")
    print(args.out / "fit_interface.json")
    return 0
