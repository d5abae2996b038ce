"""Benchmark of the fem linear solvers on the paper-scene tangent: banded Cholesky, the
pinned Cholesky for one local negative mode, the block LDL^T and banded LU for indefinite
tangents, and SuperLU (scipy, the peer).

Usage::

    python benchmarks/bench_linsolve.py [--h 0.4 0.25 0.2] [--repeat 5]

The tangent is the one of ``fem/scenes/paper_fig5_sigma5p5.toml`` (200 x 50 um substrate,
surface element ``--h`` um) at the undeformed state. Three matrices per size:

* ``spd``: the tangent itself;
* ``one local negative mode``: the vertical DOF of the top node on the probe axis with
  its diagonal lowered to -0.5 times itself (a rank-one negative update: exactly one
  negative eigenvalue, local, as a softening node at a fold's tip);
* ``many negative modes``: the same for the vertical DOFs of the top nodes within 2 um
  of the axis (about 2 per um and element size), as at the trial states of a failing
  increment.

Prints one row per matrix and solver with the median wall time of ``--repeat`` solves
and its ratio to SuperLU.

A second table times the solve with ``--pairs`` self-contact pairs added by the Woodbury
identity (:class:`fem.solve.lowrank.CoupledModel`; random pair vectors on the surface DOFs of
x = 10-16 um, where a fold stands ahead of the probe) on the ``spd`` and the ``many
negative modes`` matrices: the banded solver's capacitance ``V^T A^-1 V`` from forward
substitutions (one factorisation, two solves) against the ``1 + p``-column solve it
replaced.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, table_head

from fem.problem.scene import build, load_scene  # noqa: E402
from fem.solve.linsolve import LinearSolver, single_threaded_blas  # noqa: E402

SCENE = Path(__file__).resolve().parents[1] / "fem" / "scenes" / "paper_fig5_sigma5p5.toml"


def matrices(h_um: float) -> tuple[list[tuple[str, sp.csr_matrix]], np.ndarray | None, int]:
    """The three (name, reduced tangent) pairs of the paper scene at ``h_um`` um, the
    band ordering of its free DOFs and the mesh's DOF count."""
    scene = load_scene(SCENE).updated({"mesh": {"surface_element": h_um * 1e-6}})
    built = build(scene)
    model = built.model
    _, _, K = model.evaluate(np.zeros(model.n_dofs), matrix=True)
    A = K.A if hasattr(K, "A") else K
    A = A.tocsr()
    A.sort_indices()
    free = model.pattern.free_dofs
    pts = built.mesh.points[free // 2]
    d = A.diagonal()
    top = np.flatnonzero((pts[:, 1] == 0) & (free % 2 == 1))  # vertical DOFs, surface
    axis = top[np.argmin(np.abs(pts[top, 0]))]
    near = top[np.abs(pts[top, 0]) <= 2e-6]

    def softened(dofs):
        M = (A - sp.csr_matrix((1.5 * d[dofs], (dofs, dofs)), shape=A.shape)).tocsr()
        M.sort_indices()
        return M

    perm = (getattr(model.linear, "_band", None) or {}).get("perm")
    fold = top[(pts[top, 0] > 10e-6) & (pts[top, 0] < 16e-6)]
    return [("spd", A), ("one local negative mode", softened(np.array([axis]))),
            ("many negative modes", softened(near))], perm, built.mesh.n_dofs, fold


def time_coupled(A: sp.csr_matrix, perm: np.ndarray | None, fold: np.ndarray, p: int,
                 repeat: int, rng: np.random.Generator) -> tuple[float, float, float]:
    """Median times (s) of the Woodbury solve with ``p`` random pairs on the ``fold``
    DOFs, by the capacitance and by the ``1 + p``-column solve, and the relative
    difference of their answers."""
    from fem.solve.lowrank import CoupledModel, CoupledTangent
    from fem.solve.solver import Timings

    model = CoupledModel.__new__(CoupledModel)  # only its linear algebra
    model.linear, model.timings = LinearSolver("banded"), Timings()
    model.linear.setup(A.indptr, A.indices, perm)
    rows = rng.choice(fold, size=(p, 6))
    V = sp.csc_matrix((rng.standard_normal(6 * p), (rows.ravel(), np.repeat(np.arange(p), 6))),
                      shape=(A.shape[0], p))
    k = rng.uniform(1.0, 10.0, p) * A.diagonal().mean()
    b = rng.standard_normal(A.shape[0])

    def old():
        X = model.linear.solve(A, np.column_stack([b, V.toarray()]))
        y, Z = X[:, 0], X[:, 1:]
        w = np.linalg.solve(np.diag(1.0 / k) + V.T @ Z, V.T @ y)
        return y - Z @ w

    times: dict[str, list[float]] = {"new": [], "old": []}
    answers = {}
    with single_threaded_blas():
        for _ in range(repeat):
            for key, f in (("new", lambda: model.solve(CoupledTangent(A, V, k), b)),
                           ("old", old)):
                t0 = time.perf_counter()
                answers[key] = f()
                times[key].append(time.perf_counter() - t0)
    diff = float(np.linalg.norm(answers["new"] - answers["old"])
                 / np.linalg.norm(answers["old"]))
    return float(np.median(times["new"])), float(np.median(times["old"])), diff


def time_solver(name: str, A: sp.csr_matrix, perm: np.ndarray | None, b: np.ndarray,
                repeat: int, max_pins: int | None = None,
                method: str = "block") -> tuple[float, float, str]:
    """Median solve time (s), relative residual and the path taken by ``name``
    (``method``: the banded solver's ``indefinite_method``)."""
    s = LinearSolver(name)
    if max_pins is not None:
        s.max_pins = max_pins
    s.indefinite_method = method
    s.setup(A.indptr, A.indices, perm)
    times = []
    with single_threaded_blas():
        for _ in range(repeat):
            t0 = time.perf_counter()
            x = s.solve(A, b)
            times.append(time.perf_counter() - t0)
    res = float(np.linalg.norm(A @ x - b) / np.linalg.norm(b))
    path = ("LU" if s.lu else "block LDL^T" if s.indefinite else "pinned Cholesky"
            if s.pinned else "Cholesky" if name == "banded" else "SuperLU")
    return float(np.median(times)), res, path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--h", type=float, nargs="*", default=[0.4, 0.25, 0.2], help="um")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--pairs", type=int, nargs="*", default=[10, 20, 40])
    a = p.parse_args(argv)
    print(machine_line("bench_linsolve"))
    print(table_head("h (um)", "DOFs", "matrix", "negative eigenvalues", "solver", "path",
                     "time (ms)", "/ SuperLU", "rel. residual"))
    rng = np.random.default_rng(0)
    coupled = []
    for h in a.h:
        mats, perm, n_dofs, fold = matrices(h)
        for label, A in mats:
            lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
            n_neg = int((lu.U.diagonal() < 0).sum())  # inertia (Sylvester)
            b = rng.standard_normal(A.shape[0])
            t_ref, r_ref, _ = time_solver("superlu", A, perm, b, a.repeat)
            rows = [("superlu", None, "block"), ("banded", None, "block")]
            if n_neg:  # without the pin; and banded LU instead of the block LDL^T
                rows += [("banded", 0, "block"), ("banded", None, "lu"), ("banded", 0, "lu")]
            for name, pins, method in rows:
                t, r, path = ((t_ref, r_ref, "SuperLU") if name == "superlu"
                              else time_solver(name, A, perm, b, a.repeat, pins, method))
                label_s = ", ".join([name] + ([f"max_pins={pins}"] if pins is not None else [])
                                    + ([f"{method}"] if method == "lu" else []))
                print(f"| {h:g} | {n_dofs} | {label} | {n_neg} | {label_s} | {path} | "
                      f"{t * 1e3:.1f} | {t / t_ref:.2f} | {r:.1e} |", flush=True)
            if label != "one local negative mode":
                coupled += [(h, n_dofs, label, q, *time_coupled(A, perm, fold, q, a.repeat, rng))
                            for q in a.pairs]
    print("\n" + table_head("h (um)", "DOFs", "matrix", "pairs", "capacitance (ms)",
                            "1 + p columns (ms)", "ratio", "rel. difference"))
    for h, n_dofs, label, q, t_new, t_old, diff in coupled:
        print(f"| {h:g} | {n_dofs} | {label} | {q} | {t_new * 1e3:.1f} | {t_old * 1e3:.1f} | "
              f"{t_old / t_new:.2f} | {diff:.1e} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
