"""Benchmark of the increment predictor (issue 23, lever 3): the tangent predictor (one
extra factorisation per increment) against linear extrapolation from the last two
converged states (none), through a fold.

Usage::

    python benchmarks/bench_predictor.py [--h 0.5] [--sigma 8000] [--to 11]
                                         [--solver auto [banded ...]]

The scene is the fold tests' coarse one (``tests/fem/test_fem_folds.py``: 80 x 30 um
substrate, elastic 1.89 kPa, depth 0.4R, delta_f = 2 um, K = 2e11 N/m^3, damping 0.01),
with surface element ``--h`` um and strength ``--sigma`` Pa, slid to ``--to`` um. Both
runs go at the same time, one process each (they share the load alike). Prints the
increments, Newton iterations, cut-backs, wall and factorisation times, F_peak and the
fold outcome of each; the extrapolation pays only with the same outcome in less time.
With several ``--solver`` names it compares the linear solvers instead (tangent
predictor), all at the same time.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, table_head

R = 8.5e-6


def run_case(h_um: float, sigma: float, to_um: float, predictor: str, solver: str) -> dict:
    """One run of the coarse fold scene; its counts, times and outcome."""
    from fem.post.output import Recorder, summary
    from fem.problem.scene import Scene, build, make_path
    from fem.solve.solver import run

    d = {
        "geometry": {"radius": R, "substrate_width": 80e-6, "substrate_thickness": 30e-6},
        "material": {"shear_modulus": 1.89e3, "bulk_ratio": 2000},
        "loading": {"depth": 0.4 * R, "approach_speed": 1e-6, "hold": 17.0,
                    "slide_speed": 1e-6, "slide_distance": 16e-6},
        "mesh": {"surface_element": h_um * 1e-6, "growth": 1.25, "max_element": 3e-6,
                 "fine_margin": 3e-6, "fine_depth": 5e-6},
        "interface": {"sigma_max": sigma, "delta_f": 2e-6, "stiffness": 2e11,
                      "tangent": "implex"},
        "damping": {"factor": 0.01},
        "solver": {"initial_increment": 0.2, "max_increment": 0.05, "rtol": 1e-4,
                   "min_increment": 1e-9, "max_iterations": 20, "predictor": predictor,
                   "linear_solver": solver},
    }
    sc = Scene.from_dict(d)
    b = build(sc)  # mesh of the long slide, path cut short (as the tests)
    sc.loading["slide_distance"] = to_um * 1e-6
    b.path = make_path(sc)
    b.probe.path = b.path
    b.folds.position = b.path.position
    rec = Recorder(b)
    res = run(b.model, b.path, b.options, on_converged=rec)
    s = summary(b, res, rec)
    nuc = next((e for e in s["fold_events"] if e["event"] == "nucleation"), None)
    tm = b.model.timings
    return {"predictor": predictor, "dofs": b.mesh.n_dofs, "ok": res.success,
            "inc": res.increments, "it": res.newton_iterations, "cut": res.cutbacks,
            "wall": res.wall_time, "fac": tm.factorisation + tm.solve, "asm": tm.assembly,
            "F_peak": s["F_peak_N"], "fold": s["fold_detected"],
            "before_peak": s["fold_before_peak"],
            "nuc_x": None if nuc is None else nuc["x_m"],
            "solver": b.model.linear.name}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--h", type=float, default=0.5, help="um")
    p.add_argument("--sigma", type=float, default=8e3, help="Pa")
    p.add_argument("--to", type=float, default=11.0, help="um of slide")
    p.add_argument("--solver", nargs="*", default=["auto"],
                   help="linear solver(s); each variant runs with each")
    a = p.parse_args(argv)
    print(machine_line("bench_predictor", f"h = {a.h:g} um, sigma_max = {a.sigma:g} Pa, "
                                          f"slide to {a.to:g} um"))
    cases = [(pred, solver) for pred in ("tangent", "extrapolate") for solver in a.solver]
    if len(a.solver) > 1:  # a comparison of the linear solvers: the tangent predictor only
        cases = [("tangent", solver) for solver in a.solver]
    m = len(cases)
    with ProcessPoolExecutor(m) as pool:
        rows = list(pool.map(run_case, [a.h] * m, [a.sigma] * m, [a.to] * m,
                             [c[0] for c in cases], [c[1] for c in cases]))
    print(table_head("predictor", "linear solver", "DOFs", "completed", "increments",
                     "Newton iterations", "cut-backs", "wall (s)",
                     "factor + solve (s)", "assembly (s)", "F_peak (nN)", "fold",
                     "fold before peak", "nucleation x (um)", "first / this (wall)"))
    for r in rows:
        nuc = "-" if r["nuc_x"] is None else f"{r['nuc_x'] * 1e6:.2f}"
        fp = "-" if r["F_peak"] is None else f"{r['F_peak'] * 1e9:.1f}"
        print(f"| {r['predictor']} | {r['solver']} | {r['dofs']} | {r['ok']} | {r['inc']} | "
              f"{r['it']} | {r['cut']} | {r['wall']:.1f} | {r['fac']:.1f} | {r['asm']:.1f} | "
              f"{fp} | {r['fold']} | {r['before_peak']} | {nuc} | "
              f"{rows[0]['wall'] / r['wall']:.2f} |")
    return 0 if np.all([r["ok"] for r in rows]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
