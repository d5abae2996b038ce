"""Analytic check of the cohesive law: pull-off of a rigid cylinder against JKR (issue 5).

A rigid cylinder (radius R) is pressed into a thick incompressible neo-Hookean layer
with a contact-activated bilinear cohesive interface of adhesion energy
``W = sigma_max delta_f / 2``, then pulled off under displacement control. With a stiff,
strong interface (large Maugis parameter ``lambda = 2 sigma_max (R / (pi W E*^2))^(1/3)``,
``E* = 4 mu``) the minimum normal line force approaches the load-controlled JKR pull-off
of a cylinder, ``P_c = -(3/4) (16 pi mu W^2 R)^(1/3)`` (Barquins 1988; Chaudhury et al.
1996), at the contact half-width ``a_c = (W R^2 / (2 pi mu))^(1/3)``.

Usage::

    python benchmarks/bench_jkr.py --lam 2.5 5 10 --per-zone 6

``--per-zone`` sets the surface element from the cohesive-zone length
``l = (9 pi / 32) E* W / sigma_max^2`` (elements per zone); ``--h`` (um) overrides it.
Prints one table row per run. Every length is scaled with ``a_c`` so only the Maugis
parameter, ``a_c / R`` and the mesh matter.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, table_head

from fem.apps.jkr import jkr_pulloff_scene, run_pulloff  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lam", type=float, nargs="+", default=[5.0],
                   help="Maugis parameters to run")
    p.add_argument("--per-zone", type=float, default=6.0,
                   help="surface elements per cohesive-zone length")
    p.add_argument("--h", type=float, help="surface element in um (overrides --per-zone)")
    p.add_argument("--radius", type=float, default=50.0, help="cylinder radius in um")
    p.add_argument("--W", type=float, default=1e-3, help="adhesion energy in J/m^2")
    p.add_argument("--mu", type=float, default=1.89e3, help="shear modulus in Pa")
    a = p.parse_args(argv)
    print(machine_line("bench_jkr", f"R {a.radius} um, W {a.W * 1e3} mJ/m^2, mu {a.mu} Pa"))
    print(table_head("lambda", "sigma_max (kPa)", "delta_f (um)", "zone (um)", "h (um)", "DOFs",
                     "a_c/R", "P_min (N/m)", "P_JKR (N/m)", "P_min/P_JKR", "increments",
                     "wall (s)"))
    for lam in a.lam:
        scene, info = jkr_pulloff_scene(a.radius * 1e-6, a.W, lam, mu=a.mu,
                                        per_zone=a.per_zone,
                                        h=None if a.h is None else a.h * 1e-6)
        t0 = time.perf_counter()
        res = run_pulloff(scene)
        wall = time.perf_counter() - t0
        print(f"| {lam:g} | {info['sigma_max'] / 1e3:.3g} | {info['delta_f'] * 1e6:.3g} | "
              f"{info['zone_length'] * 1e6:.3g} | {info['h'] * 1e6:.3g} | {res['dofs']} | "
              f"{info['a_c'] / info['radius']:.3f} | {res['P_min']:.5g} | "
              f"{info['P_jkr']:.5g} | {res['P_min'] / info['P_jkr']:.4f} | "
              f"{res['increments']} | {wall:.0f} |", flush=True)
        if not res["success"] and not np.isfinite(res["P_min"]):
            print(f"#   stopped: {res['message']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
