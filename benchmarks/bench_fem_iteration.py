"""Benchmark of one Newton iteration's parts against the mesh: surface element size and
depth of the fine band.

Usage::

    python benchmarks/bench_fem_iteration.py [--h 0.4 0.25 0.2] [--fine-depth 5 3 2]
                                             [--repeat 5] [--scene SCENE]

The scene is ``fem/scenes/paper_fig5_sigma5p5.toml`` by default (200 x 50 um substrate,
fine band 5 um deep, growth 1.2 below it). For each surface element ``--h`` (um) and
fine-band depth ``--fine-depth`` (um) it builds the model and times, at rest and with
single-threaded BLAS (median of ``--repeat``):

* the residual and tangent assembly of all items (``Model.evaluate``),
* the residual alone (the line search's and the predictor's evaluations),
* the banded Cholesky and the block LDL^T factorisation with one solve (``Model.solve``;
  the block LDL^T is the path of the indefinite tangents of a fold's creep).

The factorisation cost grows with the square of the band (2 DOFs per row of the
structured mesh), so the rows of the fine band dominate it. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, median_ms, table_head

from fem.problem.scene import build, load_scene  # noqa: E402
from fem.solve.linsolve import single_threaded_blas  # noqa: E402

SCENE = Path(__file__).resolve().parents[1] / "fem" / "scenes" / "paper_fig5_sigma5p5.toml"



def iteration_costs(scene_path: Path, h: float, fine_depth: float,
                    repeat: int) -> dict[str, float | int | str]:
    """Mesh, band and the median times (ms) of one iteration's parts (``h``,
    ``fine_depth`` in m)."""
    scene = load_scene(scene_path).updated(
        {"mesh": {"surface_element": h, "fine_depth": fine_depth}})
    built = build(scene)
    model = built.model
    u = np.zeros(model.n_dofs)
    model.update(float(built.path.t_end) * 0.5)
    with single_threaded_blas():
        model.evaluate(u, matrix=True)  # warm-up (first-call allocations)
        t_tangent = median_ms(lambda: model.evaluate(u, matrix=True), repeat)
        t_residual = median_ms(lambda: model.evaluate(u, matrix=False), repeat)
        _, _, K = model.evaluate(u, matrix=True)
        b = np.random.default_rng(0).standard_normal(int(model.free.sum()))
        lin = model.linear

        def factor(indefinite: bool):
            lin._was_indefinite = indefinite  # True: straight to the block LDL^T
            model.solve(K, b)

        t_chol = median_ms(lambda: factor(False), repeat)
        t_block = median_ms(lambda: factor(True), repeat)
    band = (getattr(lin, "_band", None) or {}).get("w", "-")
    return {"mesh": f"{built.mesh.nx - 1} x {built.mesh.ny - 1}", "dofs": model.n_dofs,
            "band": band, "tangent": t_tangent, "residual": t_residual,
            "cholesky": t_chol, "block": t_block}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--h", type=float, nargs="*", default=[0.4, 0.25, 0.2], help="um")
    p.add_argument("--fine-depth", type=float, nargs="*", default=[5.0, 3.0, 2.0], help="um")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--scene", type=Path, default=SCENE)
    a = p.parse_args(argv)
    print(machine_line("bench_fem_iteration", a.scene.name))
    print(table_head("h (um)", "fine depth (um)", "elements (x × y)", "DOFs", "band",
                     "tangent + residual (ms)", "residual (ms)", "Cholesky (ms)",
                     "block LDL^T (ms)", "iteration (ms)"))
    for h in a.h:
        for fd in a.fine_depth:
            c = iteration_costs(a.scene, h * 1e-6, fd * 1e-6, a.repeat)
            it = c["tangent"] + c["block"]
            print(f"| {h:g} | {fd:g} | {c['mesh']} | {c['dofs']} | {c['band']} | "
                  f"{c['tangent']:.1f} | {c['residual']:.1f} | {c['cholesky']:.1f} | "
                  f"{c['block']:.1f} | {it:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
