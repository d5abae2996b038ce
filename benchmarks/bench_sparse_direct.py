"""Benchmark of sparse direct factorisations with a fill-reducing ordering (symbolic
analysis once per mesh, numeric refactorisation only) against the banded solvers, on the
paper scene's own tangents (issue 23, lever 1).

Usage::

    python benchmarks/bench_sparse_direct.py [--h 0.4 0.2] [--capture 120] [--samples 4]
        [--repeat 5] [--pairs 10 40] [--threads 1] [--cache DIR] [--capture-only]
        [--no-matrix-table] [--run 0]

The tangents come from ``fem/scenes/paper_fig5_sigma5p5.toml`` at surface element
``--h`` um: the scene is run for ``--capture`` s of wall time with the banded solver and
every tangent handed to the linear solver is kept (``--cache DIR`` stores them, and a
later run with the same h and budget reads them back). Each is classified by its inertia
(the number of negative eigenvalues, from PARDISO's ``L D L^T`` or else SuperLU's in
symmetric mode); up to ``--samples`` definite and ``--samples`` indefinite ones, spread
over the run, are timed, and so are the at-rest tangent with one and with many negative
modes made by lowering surface diagonals (as ``bench_linsolve.py``), for indefinite
tangents at sizes where a short run does not reach the fold.

Solvers, each on the same matrix and right-hand side (median of ``--repeat``
factorisations + solves, the back ends taking turns in each repeat so that a shared
machine's load falls on all of them alike; single-threaded BLAS; ratio = banded time /
solver time):

* ``banded``: the current code (``fem.solve.linsolve.LinearSolver("banded")``): Cholesky for a
  definite tangent; an indefinite one goes as in a fold's creep, straight to the block
  ``L D L^T`` (the previous tangent was indefinite);
* ``pardiso``: ``fem.solve.pardiso.PardisoSolver`` (MKL PARDISO, symmetric indefinite, METIS
  ordering; the analysis, timed once, is not in the per-factorisation time), 1 MKL thread
  (``--threads 1 2``: a row per thread count);
* ``cholmod``: scikit-sparse's CHOLMOD (supernodal, nested dissection analysed once,
  ``cholesky_inplace`` per matrix): definite tangents only;
* ``superlu``: ``LinearSolver("superlu")`` (MMD ordering each time, SymmetricMode);
* ``qdldl``: QDLDL (AMD, symbolic once, ``update`` per matrix; no pivoting).

Optional back ends that are not installed are left out. A second table times the
Woodbury self-contact solve (``fem.solve.lowrank.CoupledModel.solve``) of captured tangents
with self-contact pairs, and of the at-rest tangent (definite, and with many negative
modes) with ``--pairs`` random pairs on the surface ahead of the probe, banded against
``banded+pardiso``. A third replays every kept tangent in
run order through one solver object per back end (``banded``, ``pardiso`` and
``banded+pardiso``, the banded Cholesky for definite tangents and PARDISO for the rest),
so that the switching between paths counts as in a run. With ``--run S`` a fourth table
runs the scene for ``S`` s of wall time with the banded solver and with
``banded+pardiso``, both at the same time (each a process, so they share the load), and
reports the time per Newton iteration.
"""

from __future__ import annotations

import argparse
import importlib.util
import pickle
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, table_head

from fem.problem.scene import build, load_scene  # noqa: E402
from fem.solve.backends import available_solvers  # noqa: E402
from fem.solve.linsolve import LinearSolver, single_threaded_blas  # noqa: E402

SCENE = Path(__file__).resolve().parents[1] / "fem" / "scenes" / "paper_fig5_sigma5p5.toml"


def _scene(h_um: float, budget: float = float("inf"), linear_solver: str = "banded"):
    scene = load_scene(SCENE)
    scene.mesh["surface_element"] = h_um * 1e-6
    scene.solver["max_wall_time"] = budget
    scene.solver["linear_solver"] = linear_solver
    return build(scene)


def capture(h_um: float, budget: float) -> dict:
    """Run the scene for ``budget`` s with the banded solver; every tangent passed to the
    linear solver (its sparse part, and self-contact's ``V``, ``k`` where present), the
    probe travel x (um) at which it came and the band ordering."""
    from fem.solve.solver import run

    built = _scene(h_um, budget)
    model = built.model
    out = {"data": [], "x_um": [], "V": [], "k": []}
    state = {"t": 0.0, "n": 0, "stride": 1}
    update, solve = model.update, model.solve

    def on_update(t):
        state["t"] = t
        return update(t)

    def on_solve(K, b, require="any"):
        state["n"] += 1
        if state["n"] % state["stride"]:
            return solve(K, b, require)
        if len(out["data"]) >= 160:  # keep at most 160, evenly spread over the run
            for key in ("data", "x_um", "V", "k"):
                out[key] = out[key][::2]
            state["stride"] *= 2
        A = getattr(K, "A", K)
        out.setdefault("indptr", A.indptr.copy())
        out.setdefault("indices", A.indices.copy())
        out["data"].append(A.data.copy())
        out["x_um"].append(float(built.path.position(state["t"])[0]) * 1e6)
        V = getattr(K, "V", None)
        out["V"].append(None if V is None else V.copy())
        out["k"].append(None if V is None else K.k.copy())
        return solve(K, b, require)

    model.update, model.solve = on_update, on_solve
    res = run(model, built.path, built.options)
    out["perm"] = model.linear._band["perm"]
    out["n_dofs"] = built.mesh.n_dofs
    out["run"] = (f"{res.increments} increments, {res.newton_iterations} Newton iterations in "
                  f"{res.wall_time:.0f} s to x = {out['x_um'][-1]:.2f} um")
    return out


def at_rest(h_um: float) -> dict:
    """The tangent of the undeformed state (probe at its start) and the surface DOFs on
    the probe axis and within 2 um of it, for the synthetic negative modes."""
    built = _scene(h_um)
    model = built.model
    model.update(0.0)
    _, _, K = model.evaluate(np.zeros(model.n_dofs), matrix=True)
    free = model.pattern.free_dofs
    pts = built.mesh.points[free // 2]
    top = np.flatnonzero((pts[:, 1] == 0) & (free % 2 == 1))
    return {"rest": getattr(K, "A", K).data.copy(),
            "fold": top[(pts[top, 0] > 10e-6) & (pts[top, 0] < 16e-6)],
            "axis": top[np.argmin(np.abs(pts[top, 0]))],
            "near": top[np.abs(pts[top, 0]) <= 2e-6]}


def inertia(A: sp.csr_matrix) -> int:
    """Number of negative eigenvalues (Sylvester: signs of the ``L D L^T`` pivots)."""
    if "pardiso" in available_solvers():
        from fem.solve.pardiso import PardisoSolver

        s = PardisoSolver(A.indptr, A.indices)
        s.factor(A)
        return s.negative
    lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    return int((lu.U.diagonal() < 0).sum())


def softened(A: sp.csr_matrix, dofs: np.ndarray) -> sp.csr_matrix:
    """``A`` with the diagonals of ``dofs`` at -0.5 times themselves (same pattern)."""
    M = A.copy()
    rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    pos = np.flatnonzero((rows == A.indices) & np.isin(rows, dofs))
    M.data[pos] *= -0.5
    return M


def _median(f, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def _res(A, x, b) -> float:
    return float(np.linalg.norm(A @ x - b) / np.linalg.norm(b))


def time_all(A: sp.csr_matrix, b: np.ndarray, perm, n_neg: int, repeat: int,
             shared: dict) -> list[tuple[str, str, float, float]]:
    """(solver, path, median s, relative residual) of each back end on ``A``; the back
    ends take turns in each of the ``repeat`` rounds (the same load for each)."""
    band = LinearSolver("banded")
    band.setup(A.indptr, A.indices, perm)

    def banded():
        band._was_indefinite = n_neg > 0  # an indefinite tangent goes as in the creep
        return band.solve(A, b)

    runs = {"banded": banded}
    for key in [k for k in shared if k.startswith("pardiso")]:
        runs[key] = lambda par=shared[key]: par.solve(A, b)
    if "cholmod" in shared and n_neg == 0:
        F, Ac = shared["cholmod"], A.tocsc()

        def chol():
            F.cholesky_inplace(Ac)
            return F(b)

        runs["cholmod"] = chol
    slu = LinearSolver("superlu")
    runs["superlu"] = lambda: slu.solve(A, b)
    if "qdldl" in shared:
        q, U = shared["qdldl"], sp.triu(A, format="csc")

        def ldl():
            q.update(U, upper=True)
            return q.solve(b)

        runs["qdldl"] = ldl
    times: dict[str, list[float]] = {k: [] for k in runs}
    answers: dict[str, np.ndarray] = {}
    fallbacks = {k: shared[k].fallbacks for k in runs if k.startswith("pardiso")}
    for _ in range(repeat):
        for key, f in list(runs.items()):
            t0 = time.perf_counter()
            try:
                answers[key] = f()
            except Exception:  # CHOLMOD on an indefinite matrix
                runs.pop(key)
                continue
            times[key].append(time.perf_counter() - t0)
    paths = {"banded": ("LU" if band.lu else "block LDL^T" if band.indefinite else
                        "pinned Cholesky" if band.pinned else "Cholesky"),
             "cholmod": "supernodal L L^T", "superlu": "MMD, SymmetricMode",
             "qdldl": "AMD L D L^T, no pivoting"}
    for key in fallbacks:
        par = shared[key]
        paths[key] = ("fallback" if par.fallbacks > fallbacks[key] else
                      f"L D L^T, {par.negative} negative")
    return [(key, paths[key], float(np.median(times[key])), _res(A, answers[key], b))
            for key in runs if times[key]]


def backends(A: sp.csr_matrix, threads: list[int]) -> dict:
    """The installed optional back ends, analysed once on ``A``'s pattern (analysis
    times in ``shared['analysis']``, s)."""
    shared: dict = {"analysis": {}}
    if "pardiso" in available_solvers():
        from fem.solve.pardiso import PardisoSolver

        for nt in threads:
            par = PardisoSolver(A.indptr, A.indices, threads=nt)
            par.analyse(A)
            key = "pardiso" + (f", {nt} threads" if nt != 1 else "")
            shared[key], shared["analysis"][key] = par, par.analysis_time
            shared["fill"] = par.factor_nonzeros
    if importlib.util.find_spec("sksparse") is not None:
        from sksparse.cholmod import analyze

        t0 = time.perf_counter()
        shared["cholmod"] = analyze(A.tocsc(), mode="supernodal", ordering_method="nesdis")
        shared["analysis"]["cholmod"] = time.perf_counter() - t0
    if importlib.util.find_spec("qdldl") is not None:
        import qdldl

        t0 = time.perf_counter()
        shared["qdldl"] = qdldl.Solver(sp.triu(A, format="csc"), upper=True)
        shared["analysis"]["qdldl"] = time.perf_counter() - t0  # includes one factorisation
    return shared


def pick(labels: list[int], want: int) -> list[int]:
    """Up to ``want`` indices spread evenly over ``labels`` (indices into the run)."""
    if len(labels) <= want:
        return list(labels)
    return [labels[i] for i in np.linspace(0, len(labels) - 1, want).round().astype(int)]


def woodbury(cap: dict, cases: list[tuple[str, sp.csr_matrix, sp.csc_matrix, np.ndarray, int]],
             repeat: int) -> list[tuple]:
    """Coupled (self-contact) solves ``(A + V diag(k) V^T) x = b`` by
    ``CoupledModel.solve``, banded against ``banded+pardiso`` (round robin); ``cases``
    are (label, A, V, k, negative eigenvalues of A). An indefinite ``A`` goes as in a
    fold's creep (the previous tangent was indefinite)."""
    from fem.solve.backends import solver_factory
    from fem.solve.lowrank import CoupledModel, CoupledTangent
    from fem.solve.solver import Timings

    ip, ix, perm = cap["indptr"], cap["indices"], cap["perm"]
    n = len(ip) - 1
    names = ["banded"] + (["banded+pardiso"] if "pardiso" in available_solvers() else [])
    models = {}
    for name in names:
        m = CoupledModel.__new__(CoupledModel)
        m.linear, m.timings = solver_factory(name)(ip, ix, perm), Timings()
        models[name] = m
    b = np.random.default_rng(3).standard_normal(n)
    out = []
    for label, A, V, k, n_neg in cases:
        K = CoupledTangent(A, V, k)
        full = A + V @ sp.diags(k) @ V.T
        times = {name: [] for name in names}
        answers = {}
        for _ in range(repeat):
            for name, m in models.items():
                m.linear._was_indefinite = n_neg > 0
                t0 = time.perf_counter()
                answers[name] = m.solve(K, b)
                times[name].append(time.perf_counter() - t0)
        row = [label, n_neg, V.shape[1]]
        for name in names:
            row += [float(np.median(times[name])), _res(full, answers[name], b)]
        out.append(tuple(row))
    return out


def pairs(cap: dict, A: sp.csr_matrix, p: int, rng: np.random.Generator):
    """``p`` random self-contact pair vectors (6 entries each) on the surface DOFs at
    x = 10-16 um, where a fold stands ahead of the probe (as ``bench_linsolve.py``),
    and stiffnesses of 1-10 times the mean diagonal."""
    fold = cap["fold"]
    rows = rng.choice(fold, size=(p, 6))
    V = sp.csc_matrix((rng.standard_normal(6 * p), (rows.ravel(), np.repeat(np.arange(p), 6))),
                      shape=(A.shape[0], p))
    return V, rng.uniform(1.0, 10.0, p) * A.diagonal().mean()


def replay(cap: dict, names: list[str]) -> list[tuple]:
    """Every kept tangent in run order (with its self-contact pairs, by
    ``CoupledModel.solve``) through each back end, one solver object per back end as in
    a run: (name, ms per tangent, largest relative residual, paths)."""
    from fem.solve.backends import solver_factory
    from fem.solve.lowrank import CoupledModel, CoupledTangent
    from fem.solve.solver import Timings

    ip, ix, perm = cap["indptr"], cap["indices"], cap["perm"]
    n = len(ip) - 1
    rng = np.random.default_rng(4)
    bs = [rng.standard_normal(n) for _ in cap["data"]]
    models = {}
    for name in names:
        m = CoupledModel.__new__(CoupledModel)
        m.linear, m.timings = solver_factory(name)(ip, ix, perm), Timings()
        models[name] = m
    worst = dict.fromkeys(names, 0.0)
    total = dict.fromkeys(names, 0.0)
    for data, V, k, b in zip(cap["data"], cap["V"], cap["k"], bs, strict=True):
        A = sp.csr_matrix((data, ix, ip), shape=(n, n))
        K = CoupledTangent(A, V, k) if V is not None and V.shape[1] else A
        full = A if K is A else A + V @ sp.diags(k) @ V.T
        for name, m in models.items():  # round robin: the same load for each
            t0 = time.perf_counter()
            x = m.solve(K, b)
            total[name] += time.perf_counter() - t0
            worst[name] = max(worst[name], _res(full, x, b))
    out = []
    for name, m in models.items():
        lin = m.linear
        paths = ", ".join(f"{key} {getattr(lin, key)}" for key in
                          ("cholesky", "factorisations", "pinned", "indefinite", "lu",
                           "fallbacks") if getattr(lin, key, 0))
        out.append((name, 1e3 * total[name] / len(bs), worst[name], paths))
    return out


def run_scene(h_um: float, budget: float, name: str) -> dict:
    """A ``budget``-s run of the scene with back end ``name``."""
    from fem.solve.solver import run

    built = _scene(h_um, budget, name)
    res = run(built.model, built.path, built.options)
    tm = built.model.timings
    it = max(res.newton_iterations, 1)
    return {"x": float(built.path.position(res.time)[0]) * 1e6, "inc": res.increments,
            "it": res.newton_iterations, "wall": res.wall_time,
            "ms_it": 1e3 * res.wall_time / it, "fac_it": 1e3 * tm.factorisation / it,
            "solve_it": 1e3 * tm.solve / it, "asm_it": 1e3 * tm.assembly / it}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--h", type=float, nargs="*", default=[0.4, 0.2], help="um")
    p.add_argument("--capture", type=float, default=120.0, help="s of wall time per size")
    p.add_argument("--samples", type=int, default=4)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--cache", type=Path, default=None)
    p.add_argument("--run", type=float, default=0.0, help="s per solver (0: no runs)")
    p.add_argument("--pairs", type=int, nargs="*", default=[10, 40],
                   help="random self-contact pairs of the Woodbury table")
    p.add_argument("--threads", type=int, nargs="*", default=[1],
                   help="MKL threads of the PARDISO rows")
    p.add_argument("--no-matrix-table", action="store_true",
                   help="only the Woodbury, replay (and --run) tables")
    p.add_argument("--capture-only", action="store_true", help="fill --cache and stop")
    a = p.parse_args(argv)
    extra = [n for n in ("pypardiso", "sksparse", "qdldl") if importlib.util.find_spec(n)]
    print(machine_line("bench_sparse_direct", "optional: " + (", ".join(extra) or "none")))
    rng = np.random.default_rng(0)
    main_rows, wood_rows, replay_rows, notes = [], [], [], []
    for h in a.h:
        cache = a.cache / f"tangents_h{h:g}_{a.capture:g}s.pkl" if a.cache else None
        if cache is not None and cache.exists():
            cap = pickle.loads(cache.read_bytes())
        else:
            cap = capture(h, a.capture)
            if cache is not None:
                cache.parent.mkdir(parents=True, exist_ok=True)
                cache.write_bytes(pickle.dumps(cap))
        if a.capture_only:
            print(f"- h = {h:g} um: {cap['run']}, {len(cap['data'])} tangents kept")
            continue
        ip, ix = cap["indptr"], cap["indices"]
        n = len(ip) - 1
        cap.update(at_rest(h))

        def mat(data, ix=ix, ip=ip, n=n):
            return sp.csr_matrix((data, ix, ip), shape=(n, n))

        neg = [inertia(mat(d)) for d in cap["data"]]
        definite = [i for i, m in enumerate(neg) if m == 0]
        indefinite = [i for i, m in enumerate(neg) if m > 0]
        notes.append(f"h = {h:g} um: {n} free DOFs ({cap['n_dofs']} in the mesh), capture "
                     f"{cap['run']}; {len(cap['data'])} tangents, {len(indefinite)} "
                     f"indefinite")
        rest = mat(cap["rest"])
        shared = backends(rest, a.threads)
        if "analysis" in shared:
            notes.append(f"h = {h:g} um analysis (once per mesh): " + ", ".join(
                f"{k} {v * 1e3:.0f} ms" for k, v in shared["analysis"].items())
                + (f"; PARDISO L non-zeros {shared['fill']}" if "fill" in shared else ""))
        cases = [(f"run x = {cap['x_um'][i]:.2f} um", mat(cap["data"][i]), neg[i])
                 for i in pick(definite, a.samples) + pick(indefinite, a.samples)]
        one = softened(rest, np.array([cap["axis"]]))
        many = softened(rest, cap["near"])
        cases += [("at rest, one negative mode", one, inertia(one)),
                  ("at rest, many negative modes", many, inertia(many))]
        if a.no_matrix_table:
            cases = []
        with single_threaded_blas():
            for label, A, n_neg in cases:
                b = rng.standard_normal(n)
                rows = time_all(A, b, cap["perm"], n_neg, a.repeat, shared)
                t_ref = rows[0][2]
                for name, path, t, r in rows:
                    main_rows.append((h, n, label, n_neg, name, path, t, t_ref / t, r))
            with_pairs = [i for i, V in enumerate(cap["V"]) if V is not None
                          and V.shape[1] > 0]
            wcases = [(f"run x = {cap['x_um'][i]:.2f} um", mat(cap["data"][i]), cap["V"][i],
                       cap["k"][i], neg[i]) for i in pick(with_pairs, a.samples)]
            for q in a.pairs:
                for label, A in (("at rest", rest), ("at rest, many negative modes", many)):
                    V, k = pairs(cap, A, q, rng)
                    wcases.append((f"{label}, random pairs", A, V, k, inertia(A)))
            wood_rows += [(h, n, *row) for row in woodbury(cap, wcases, a.repeat)]
            names = ["banded"] + (["pardiso", "banded+pardiso"]
                                  if "pardiso" in available_solvers() else [])
            replay_rows += [(h, n, len(cap["data"]), len(indefinite), *row)
                            for row in replay(cap, names)]
    print(table_head("h (um)", "free DOFs", "tangent", "negative eigenvalues", "solver",
                     "path", "factor + solve (ms)", "banded / this", "rel. residual"))
    for h, n, label, n_neg, name, path, t, ratio, r in main_rows:
        print(f"| {h:g} | {n} | {label} | {n_neg} | {name} | {path} | {t * 1e3:.1f} | "
              f"{ratio:.2f} | {r:.1e} |")
    print()
    for line in notes:
        print(f"- {line}")
    if wood_rows:
        print("\n" + table_head("h (um)", "free DOFs", "tangent", "negative eigenvalues",
                                "pairs", "banded (ms)", "banded rel. residual",
                                "banded+pardiso (ms)", "banded+pardiso rel. residual",
                                "banded / banded+pardiso"))
        for row in wood_rows:
            h, n, label, n_neg, q, tb, rb = row[:7]
            tail = (f"{row[7] * 1e3:.1f} | {row[8]:.1e} | {tb / row[7]:.2f}"
                    if len(row) > 7 else "- | - | -")
            print(f"| {h:g} | {n} | {label} | {n_neg} | {q} | {tb * 1e3:.1f} | {rb:.1e} | "
                  f"{tail} |")
    if replay_rows:
        print("\n" + table_head("h (um)", "free DOFs", "tangents", "indefinite", "solver",
                                "ms per tangent", "banded / this", "largest rel. residual",
                                "paths"))
        ref = {}
        for h, n, m, m_ind, name, ms, worst, paths in replay_rows:
            ref.setdefault(h, ms)
            print(f"| {h:g} | {n} | {m} | {m_ind} | {name} | {ms:.1f} | {ref[h] / ms:.2f} | "
                  f"{worst:.1e} | {paths} |")
    if a.run > 0:
        from concurrent.futures import ProcessPoolExecutor

        names = ["banded"] + (["banded+pardiso"] if "pardiso" in available_solvers() else [])
        print("\n" + table_head("h (um)", "solver", "wall (s)", "x reached (um)",
                                "increments", "Newton iterations", "ms / iteration",
                                "factor + solve ms / iteration", "assembly ms / iteration",
                                "banded / this (ms / iteration)"))
        for h in a.h:  # the back ends side by side, at the same time (same load)
            with ProcessPoolExecutor(len(names)) as pool:
                runs = list(pool.map(run_scene, [h] * len(names), [a.run] * len(names),
                                     names))
            for name, r in zip(names, runs, strict=True):
                print(f"| {h:g} | {name} | {r['wall']:.0f} | {r['x']:.2f} | {r['inc']} | "
                      f"{r['it']} | {r['ms_it']:.0f} | {r['fac_it'] + r['solve_it']:.0f} | "
                      f"{r['asm_it']:.0f} | {runs[0]['ms_it'] / r['ms_it']:.2f} |",
                      flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
