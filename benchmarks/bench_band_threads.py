"""Threads for one scene's factorisations (issue 23, lever 4): the banded Cholesky
(``dpbtrf``) and the block ``L D Lᵀ`` of indefinite tangents with one and two OpenBLAS
threads, on the paper scene's tangent.

Usage::

    python benchmarks/bench_band_threads.py [--h 0.4 0.2] [--repeat 15]

The tangent is that of ``fem/scenes/paper_fig5_sigma5p5.toml`` (200 x 50 um substrate,
surface element ``--h`` um) at the undeformed state, in the solver's band order. Each
factorisation is timed ``--repeat`` times per thread count, the counts alternating twice;
the table gives the smallest median (ms). Run it alone on the machine: threads compete
with anything else running.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import threadpoolctl
from scipy.linalg.lapack import dpbtrf

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, table_head  # noqa: E402

from fem.problem.scene import build, load_scene  # noqa: E402
from fem.solve.linsolve import LinearSolver  # noqa: E402

SCENE = Path(__file__).resolve().parents[1] / "fem" / "scenes" / "paper_fig5_sigma5p5.toml"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--h", type=float, nargs="*", default=[0.4, 0.2], help="um")
    p.add_argument("--repeat", type=int, default=15)
    a = p.parse_args(argv)
    print(machine_line("bench_band_threads"))
    print(table_head("h (um)", "unknowns", "half-band", "dpbtrf, 1 thread (ms)",
                     "2 threads (ms)", "block L D L^T, 1 thread (ms)", "2 threads (ms)"))
    for h in a.h:
        built = build(load_scene(SCENE).updated({"mesh": {"surface_element": h * 1e-6}}))
        model = built.model
        _, _, K = model.evaluate(np.zeros(model.n_dofs), matrix=True)
        A = (K.A if hasattr(K, "A") else K).tocsr()
        ls = LinearSolver("banded")
        ls.setup(A.indptr, A.indices)
        band = ls._band
        n, w = band["n"], band["w"]
        abT = np.zeros((n, w + 1))
        abT.ravel()[band["chol_flat"]] = A.data[band["up"]]
        b = np.random.default_rng(0).standard_normal(n)[band["perm"]]
        t: dict[tuple[str, int], list[float]] = {}
        for threads in (1, 2, 1, 2):
            with threadpoolctl.threadpool_limits(threads):
                for what in ("dpbtrf", "block"):
                    ts = []
                    for _ in range(a.repeat if what == "dpbtrf" else max(3, a.repeat // 2)):
                        c = abT.T.copy(order="F")
                        t0 = time.perf_counter()
                        if what == "dpbtrf":
                            dpbtrf(c, lower=0, overwrite_ab=1)
                        else:
                            ls._block_ldl(A, b)
                        ts.append(time.perf_counter() - t0)
                    t.setdefault((what, threads), []).append(float(np.median(ts)))
        ms = {k: 1e3 * min(v) for k, v in t.items()}
        print(f"| {h:g} | {n} | {w} | {ms['dpbtrf', 1]:.1f} | {ms['dpbtrf', 2]:.1f} | "
              f"{ms['block', 1]:.1f} | {ms['block', 2]:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
