"""Benchmark of the tangent's scatter into CSR and of the banded Cholesky's set-up against
a previous revision of the same code, in the same process (issue 23, lever 5).

Usage::

    python benchmarks/bench_scatter_band.py [--h 0.4 0.25 0.2] [--repeat 21]
        [--baseline REV]

For each surface element ``--h`` (um) the tangent of ``fem/scenes/paper_fig5_sigma5p5.toml``
(probe half-way along its path, substrate at rest) is assembled once; then, the two
revisions taking turns within each of ``--repeat`` rounds, in alternating order (a shared
machine's load falls on both alike; single-threaded BLAS), this times:

* ``scatter``: ``SparsePattern.matrix`` on the items' tangent values (``fem/core/assembly.py``);
* ``Cholesky (definite)``: ``LinearSolver("banded").solve(K, b, require="definite")``, the
  band filled from ``K`` + ``dpbtrf`` + ``dpbtrs`` (``fem/solve/linsolve.py``; PARDISO's
  ``banded+pardiso`` takes this path for definite tangents);
* ``Cholesky (any)``: ``LinearSolver("banded").solve(K, b)``, the pinned Cholesky's path
  (the banded solver's default for a definite tangent);
* ``block LDL^T``: the same solve after an indefinite tangent (straight to the block
  tridiagonal ``L D L^T``, the path of a fold's creep), on ``K`` (every block by Cholesky)
  and on ``K`` with three surface diagonals lowered to -0.5 times themselves (three
  negative eigenvalues near x = 10-16 um: LU blocks there);
* for scale, the items' tangent evaluation (``Model.evaluate``, current code).

``--baseline`` (default: the merge base of ``HEAD`` and ``main``) is read with
``git show REV:path``; both modules import only numpy and scipy. Prints a markdown table:
medians and minima in ms, ratio = baseline median / current median (> 1: faster now), and
the largest difference between the two results (relative).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _common import machine_line, table_head  # noqa: E402

from fem.core.assembly import SparsePattern  # noqa: E402
from fem.problem.scene import build, load_scene  # noqa: E402
from fem.solve.linsolve import LinearSolver, single_threaded_blas  # noqa: E402

SCENE = ROOT / "fem" / "scenes" / "paper_fig5_sigma5p5.toml"


def old_module(rev: str, path: str, name: str, tmp: Path):
    """The module at ``path`` as of git revision ``rev``, imported as ``name``."""
    text = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{path}"], check=True,
                          capture_output=True, text=True).stdout
    file = tmp / f"{name}.py"
    file.write_text(text)
    spec = importlib.util.spec_from_file_location(name, file)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def time_size(h: float, repeat: int, old_asm, old_lin) -> list[str]:
    """The table rows of surface element ``h`` (um)."""
    scene = load_scene(SCENE).updated({"mesh": {"surface_element": h * 1e-6},
                                       "solver": {"linear_solver": "banded"}})
    built = build(scene)
    model = built.model
    model.update(float(built.path.t_end) * 0.5)
    u = np.zeros(model.n_dofs)
    blocks = [it.pattern() for it in model.items]
    new_p = SparsePattern(model.n_dofs, model.free, blocks)
    old_p = old_asm.SparsePattern(model.n_dofs, model.free, blocks)
    values = [e.matrix for e in (it.evaluate(u, matrix=True) for it in model.items)]
    K = new_p.matrix(values)
    band = model.linear._band
    solvers = {}
    for key, mod in (("current", sys.modules[LinearSolver.__module__]), ("baseline", old_lin)):
        s = mod.LinearSolver("banded")
        s.setup(K.indptr, K.indices, band["perm"])
        solvers[key] = s
    b = np.random.default_rng(0).standard_normal(K.shape[0])
    # an indefinite tangent as in a fold's creep: the vertical diagonals of the surface
    # nodes at x = 10-16 um lowered to -0.5 times themselves (one negative mode each)
    free = model.pattern.free_dofs
    pts = built.mesh.points[free // 2]
    soft = np.flatnonzero((pts[:, 1] == 0) & (free % 2 == 1) & (pts[:, 0] > 10e-6)
                          & (pts[:, 0] < 16e-6))[::4][:3]
    neg = len(soft)
    Kneg = K.copy()
    Kneg.data[new_p.diagonal[soft]] *= -0.5

    def block(s, A):
        s._was_indefinite = True  # straight to the block L D L^T, as in a fold's creep
        return s.solve(A, b)
    steps = {
        "scatter": {"baseline": lambda: old_p.matrix(values).data,
                    "current": lambda: new_p.matrix(values).data},
        "Cholesky (definite)": {k: (lambda s=s: s.solve(K, b, require="definite"))
                                for k, s in solvers.items()},
        "Cholesky (any)": {k: (lambda s=s: s.solve(K, b)) for k, s in solvers.items()},
        "block LDL^T (definite)": {k: (lambda s=s: block(s, K)) for k, s in solvers.items()},
        f"block LDL^T ({neg} negative)": {k: (lambda s=s: block(s, Kneg))
                                         for k, s in solvers.items()},
        "tangent evaluation (for scale)": {
            "current": lambda: model.evaluate(u, matrix=True) and None},
    }
    rows = []
    for step, runs in steps.items():
        times = {k: [] for k in runs}
        out = {}
        with single_threaded_blas():
            for i in range(repeat):  # the order alternates (caches warmed by the other)
                for k, f in list(runs.items())[::1 if i % 2 else -1]:
                    t0 = time.perf_counter()
                    out[k] = f()
                    times[k].append(time.perf_counter() - t0)
        med = {k: 1e3 * float(np.median(v)) for k, v in times.items()}
        low = {k: 1e3 * float(np.min(v)) for k, v in times.items()}
        if "baseline" in runs:
            diff = float(np.max(np.abs(out["current"] - out["baseline"]))
                         / np.max(np.abs(out["baseline"])))
            cells = (f"{med['baseline']:.2f} | {med['current']:.2f} | "
                     f"{low['baseline']:.2f} | {low['current']:.2f} | "
                     f"{med['baseline'] / med['current']:.2f} | {diff:.1e}")
        else:
            cells = f"– | {med['current']:.2f} | – | {low['current']:.2f} | – | –"
        rows.append(f"| {h:g} | {K.shape[0]} | {band['w']} | {step} | {cells} |")
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--h", type=float, nargs="*", default=[0.4, 0.25, 0.2], help="um")
    p.add_argument("--repeat", type=int, default=21)
    p.add_argument("--baseline", default=None)
    a = p.parse_args(argv)
    rev = a.baseline or subprocess.run(
        ["git", "-C", str(ROOT), "merge-base", "HEAD", "main"], check=True,
        capture_output=True, text=True).stdout.strip()
    tmp = Path(tempfile.mkdtemp())
    old_asm = old_module(rev, "fem/core/assembly.py", "old_assembly", tmp)
    old_lin = old_module(rev, "fem/solve/linsolve.py", "old_linsolve", tmp)
    print(machine_line("bench_scatter_band", SCENE.name, f"baseline {rev[:10]}",
                       f"load average {os.getloadavg()[0]:.1f}"))
    print(table_head("h (um)", "free DOFs", "band", "step", "baseline (ms)", "current (ms)",
                     "baseline min (ms)", "current min (ms)", "baseline / current",
                     "max rel. difference"))
    for h in a.h:
        for line in time_size(h, a.repeat, old_asm, old_lin):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
