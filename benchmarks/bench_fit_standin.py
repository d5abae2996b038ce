"""The interface fit's own cost and accuracy on the analytic stand-in (no fem): simulations
used, wall time and errors per fit, for interfaces spread over the search range.

``python benchmarks/bench_fit_standin.py [--budget 40]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from _common import machine_line, table_head

TRUTHS = [(2.2e3, 1.9e-6), (3.3e3, 3.1e-6), (4.1e3, 2.7e-6), (7.2e3, 1.1e-6), (9.5e3, 0.8e-6),
          (14e3, 0.6e-6)]


def main() -> None:
    from afmconfocal.fit import FitConfig, fit_measurements
    from afmconfocal.fit.standin import standin_measurements

    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=int, default=40)
    a = ap.parse_args()
    cfg = FitConfig(simulator="standin", budget=a.budget)
    print(machine_line("bench_fit_standin", f"budget {a.budget}", "machine shared"))
    print(table_head("σ_max (kPa)", "δ_f (µm)", "simulations", "wall time (s)",
                     "σ_max error (%)", "W_ad error (%)", "σ_max region (kPa)",
                     "truth in region"))
    for s, d in TRUTHS:
        meas = standin_measurements(s, d, seed=11)
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            r = fit_measurements(meas, Path(tmp) / "store", cfg)
            wall = time.perf_counter() - t
        lo, hi = r.intervals["sigma_max_Pa"]
        print(f"| {s / 1e3:.3g} | {d * 1e6:.3g} | {r.simulations} | {wall:.1f} | "
              f"{100 * (r.best.sigma_max_Pa / s - 1):+.2f} | "
              f"{100 * (r.best.W_ad_J_m2 / (s * d / 2) - 1):+.2f} | {lo / 1e3:.3g}–"
              f"{hi / 1e3:.3g} | {r.contains(s, d)} |")


if __name__ == "__main__":
    main()
