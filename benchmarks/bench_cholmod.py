"""Benchmark of CHOLMOD (scikit-sparse) against the banded Cholesky on the paper scene's
definite tangent: fill-reducing orderings, supernodal and simplicial, symbolic analysis
once and numeric refactorisation only (issue 23, lever 1).

Usage::

    python benchmarks/bench_cholmod.py [--h 0.4 0.25 0.2] [--repeat 7]
        [--orderings amd metis nesdis natural] [--modes supernodal simplicial]

For each surface element ``--h`` (um) the tangent of ``fem/scenes/paper_fig5_sigma5p5.toml``
with the probe half-way along its path and the substrate at rest (definite, the pattern of
every tangent of the run) is factored and solved once per repeat by each variant, the
variants taking turns within a repeat so that a shared machine's load falls on all alike
(median of ``--repeat``; single-threaded BLAS for the banded solver):

* ``banded``: the current code, ``LinearSolver("banded").solve(K, b, require="definite")``
  (``dpbtrf`` + ``dpbtrs`` on the column-by-column band);
* ``cholmod <mode> <ordering>``: ``sksparse.cholmod.analyze`` once, then per matrix
  ``factor.cholesky_inplace(K)`` and ``factor(b)``; ``natural`` is CHOLMOD on the band
  ordering of the banded solver (the matrix permuted once per call, counted).

CHOLMOD's supernodal factorisation calls the system BLAS/LAPACK (``libblas.so.3``); the
header line says which library that resolves to (run with
``LD_LIBRARY_PATH=/usr/lib/x86_64-linux-gnu/openblas-serial`` for OpenBLAS without changing
the system's alternatives). Prints a markdown table; ratio = banded time / variant time
(> 1: faster than the current code).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, table_head

from fem.problem.scene import build, load_scene  # noqa: E402
from fem.solve.linsolve import LinearSolver, single_threaded_blas  # noqa: E402

SCENE = Path(__file__).resolve().parents[1] / "fem" / "scenes" / "paper_fig5_sigma5p5.toml"


def _blas() -> str:
    """The BLAS library this process loaded for CHOLMOD (from /proc/self/maps)."""
    try:
        maps = open("/proc/self/maps").read().split()
    except OSError:
        return "unknown"
    libs = sorted({os.path.realpath(p) for p in maps
                   if p.startswith("/") and ("libblas" in p or "openblas.so" in p
                                             or "libopenblas" in p)
                   and "scipy_openblas" not in p and "numpy" not in p})
    return ", ".join(libs) or "none"


def tangent(h_um: float) -> tuple[sp.csr_matrix, np.ndarray]:
    """The scene's tangent at rest with the probe half-way, and the band ordering."""
    scene = load_scene(SCENE).updated({"mesh": {"surface_element": h_um * 1e-6},
                                       "solver": {"linear_solver": "banded"}})
    built = build(scene)
    model = built.model
    model.update(float(built.path.t_end) * 0.5)
    _, _, K = model.evaluate(np.zeros(model.n_dofs), matrix=True)
    K = getattr(K, "A", K)
    return K, model.linear._band["perm"]


def variants(K: sp.csr_matrix, perm: np.ndarray, orderings: list[str],
             modes: list[str]) -> tuple[dict, dict]:
    """name -> f(b) factoring K anew and solving; name -> (analysis s, factor nnz)."""
    from sksparse.cholmod import analyze

    band = LinearSolver("banded")
    band.setup(K.indptr, K.indices, perm)
    runs = {"banded": lambda b: band.solve(K, b, require="definite")}
    info = {"banded": (0.0, band._band["w"] * K.shape[0])}
    Kc = sp.csc_matrix((K.data, K.indices, K.indptr), shape=K.shape)  # symmetric: CSR = CSC
    for mode in modes:
        for ordering in orderings:
            name = f"cholmod {mode} {ordering}"
            t0 = time.perf_counter()
            if ordering == "natural":
                P = Kc[perm][:, perm].tocsc()
                F = analyze(P, mode=mode, ordering_method="natural")
            else:
                F = analyze(Kc, mode=mode, ordering_method=ordering)
            F.cholesky_inplace(P if ordering == "natural" else Kc)
            t_analysis = time.perf_counter() - t0
            info[name] = (t_analysis, F.L().nnz)
            if ordering == "natural":
                def run(b, F=F):
                    P = Kc[perm][:, perm].tocsc()
                    F.cholesky_inplace(P)
                    x = np.empty_like(b)
                    x[perm] = F(b[perm])
                    return x
            else:
                def run(b, F=F):
                    F.cholesky_inplace(Kc)
                    return F(b)
            runs[name] = run
    return runs, info


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--h", type=float, nargs="*", default=[0.4, 0.25, 0.2], help="um")
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--orderings", nargs="*", default=["amd", "metis", "nesdis", "natural"])
    p.add_argument("--modes", nargs="*", default=["supernodal", "simplicial"])
    a = p.parse_args(argv)
    try:
        import sksparse.cholmod  # noqa: F401  (loads CHOLMOD and its BLAS)
    except ImportError:
        print("bench_cholmod: scikit-sparse is not installed (pip install "
              "'afmconfocal[cholmod]', which needs SuiteSparse's headers)", file=sys.stderr)
        return 1

    print(machine_line("bench_cholmod", SCENE.name, f"CHOLMOD BLAS: {_blas()}",
                       f"load average {os.getloadavg()[0]:.1f}"))
    print(table_head("h (um)", "free DOFs", "solver", "analysis + 1st factor (ms)",
                     "nnz(L) (M)", "factor + solve (ms)", "banded / this", "rel. residual"))
    rng = np.random.default_rng(0)
    for h in a.h:
        K, perm = tangent(h)
        b = rng.standard_normal(K.shape[0])
        runs, info = variants(K, perm, a.orderings, a.modes)
        times = {k: [] for k in runs}
        out = {}
        with single_threaded_blas():
            for _ in range(a.repeat):
                for k, f in runs.items():
                    t0 = time.perf_counter()
                    out[k] = f(b)
                    times[k].append(time.perf_counter() - t0)
        ref = float(np.median(times["banded"]))
        for k in runs:
            t = float(np.median(times[k]))
            res = np.linalg.norm(K @ out[k] - b) / np.linalg.norm(b)
            print(f"| {h:g} | {K.shape[0]} | {k} | {1e3 * info[k][0]:.0f} | "
                  f"{info[k][1] / 1e6:.2f} | {1e3 * t:.1f} | {ref / t:.2f} | {res:.1e} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
