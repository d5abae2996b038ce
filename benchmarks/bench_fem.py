"""Benchmark of the fem core: per-Newton-iteration cost and a full indentation vs FElupe.

Usage::

    python benchmarks/bench_fem.py                       # 0.2 um surface elements
    python benchmarks/bench_fem.py --surface-element 0.5e-6 --sizes 1e-6 0.5e-6
    python benchmarks/bench_fem.py --json out.json --skip-felupe

Part 1 times one Newton iteration (assembly, factorisation, solve) at an indented state
for several surface element sizes (DOF counts). Part 2 indents the paper's geometry
(200 x 50 um, R = 8.5 um, mu = 1.89 kPa, kappa = 5000 mu) to 0.4R with fem's adaptive
increments (the "whole indentation" time), then with a uniform schedule (default 20
increments) in fem and in FElupe on the same mesh, material, penalty and relative residual
tolerance, and reports the time per converged increment of both (best of ``--repeat``
alternating runs; FElupe with its default BLAS threading, fem single-threaded as it runs).
With the compiled substrate kernel (numba) the uniform schedule is also run with the numpy
kernel in the same rounds (the code before the kernel: the ratio, and the forces' largest
relative difference).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine

from fem.problem.scene import Scene, build  # noqa: E402
from fem.solve.solver import run  # noqa: E402

R = 8.5e-6


def indentation_scene(h: float, rtol: float, depth: float = 0.4 * R) -> Scene:
    """Approach-only scene of the paper geometry."""
    return Scene.from_dict({
        "geometry": {"radius": R, "substrate_width": 200e-6, "substrate_thickness": 50e-6},
        "material": {"shear_modulus": 1.89e3, "bulk_ratio": 5000},
        "loading": {"depth": depth, "approach_speed": 1e-6, "hold": 0.0, "slide_speed": 1e-6,
                    "slide_distance": 0.0},
        "mesh": {"surface_element": h},
        "solver": {"initial_increment": 0.1, "max_increment": 0.34, "rtol": rtol,
                   "linear_solver": "banded"},
    })


def iteration_split(h: float, repeats: int = 3) -> dict:
    """Time the parts of one Newton iteration at 1 um depth (the 0.4R run's mesh)."""
    built = build(indentation_scene(h, 1e-8))
    model = built.model
    model.update(1.0)  # probe 1 um deep
    u = np.zeros(model.n_dofs)
    out = {"h_m": h, "dofs": built.mesh.n_dofs, "free_dofs": int(model.free.sum()),
           "elements": built.mesh.n_cells, "nnz": model.pattern.nnz,
           "pattern_setup_s": model.pattern.setup_time}
    t_asm, t_fac, t_sol = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _, r, K = model.evaluate(u, matrix=True)
        t_asm.append(time.perf_counter() - t0)
        f0, s0 = model.linear.factor_time, model.linear.solve_time
        model.solve(K, -r[model.free])
        t_fac.append(model.linear.factor_time - f0)
        t_sol.append(model.linear.solve_time - s0)
    out.update(assembly_s=min(t_asm), factorisation_s=min(t_fac), solve_s=min(t_sol))
    out["iteration_s"] = out["assembly_s"] + out["factorisation_s"] + out["solve_s"]
    return out


def fem_indentation(h: float, rtol: float, increments: int | None = None,
                    kernel: str | None = None) -> tuple:
    """fem to 0.4R: adaptive increments, or at most ``increments`` uniform ones (cut back
    where needed; FElupe then gets the depths fem converged at); ``kernel`` the substrate
    kernel (``numba`` or ``numpy``; default: fem's, :mod:`fem.physics.continuum_kernel`)."""
    scene = indentation_scene(h, rtol)
    if increments:
        dt = 0.4 * R / 1e-6 / increments
        scene = scene.updated({"solver": {"initial_increment": dt, "max_increment": dt}})
    built = build(scene)
    if kernel is not None:
        built.solid.kernel = kernel
    depths, forces = [], []

    def record(t, u, it):
        depths.append(R - built.path.position(t)[1])
        forces.append(built.probe.line_force(u)[1])

    t0 = time.perf_counter()
    res = run(built.model, built.path, built.options, on_converged=record)
    wall = time.perf_counter() - t0
    tm = built.model.timings
    out = {"success": res.success, "increments": res.increments,
           "newton_iterations": res.newton_iterations, "cutbacks": res.cutbacks,
           "wall_time_s": wall, "per_increment_s": wall / max(res.increments, 1),
           "assembly_s": tm.assembly, "factorisation_s": tm.factorisation,
           "solve_s": tm.solve, "line_search_s": tm.line_search,
           "normal_force_end_N_per_m": forces[-1], "kernel": built.solid.kernel}
    return built, np.array(depths), np.array(forces), out


def full_indentation(h: float, rtol: float, felupe: bool, increments: int,
                     repeat: int = 1) -> dict:
    """fem adaptive; then fem and FElupe on the same uniform schedule (best of ``repeat``
    alternating runs of each)."""
    built, _, _, adaptive = fem_indentation(h, rtol)
    out = {"h_m": h, "dofs": built.mesh.n_dofs, "mesh": built.mesh.describe(),
           "fem_adaptive": adaptive}
    for attempt in range(4):  # FElupe has no cutback: refine the schedule until it converges
        n_inc = increments * 2**attempt
        built, depths, forces, fixed = fem_indentation(h, rtol, n_inc)
        out["fem_uniform"] = {"schedule": n_inc, **fixed}
        if not felupe:
            return out
        from fem.apps.crosscheck import felupe_indentation

        try:
            ref = felupe_indentation(built, depths, tol=rtol)
            break
        except Exception as exc:
            out.setdefault("felupe_failures", []).append(f"{n_inc} increments: {exc!r}")
            print(f"FElupe failed with {n_inc} uniform increments; refining", flush=True)
    else:
        return out
    fem_times, felupe_times = [fixed["wall_time_s"]], [ref.wall_time]
    numpy_kernel = fixed["kernel"] != "numpy"  # also time the numpy kernel (pre-compiled code)
    numpy_times, numpy_forces, numpy_inc = [], None, None
    for k in range(repeat):  # alternate the codes: the machine's load varies
        if numpy_kernel:
            _, _, numpy_forces, o = fem_indentation(h, rtol, n_inc, kernel="numpy")
            numpy_times.append(o["wall_time_s"])
            numpy_inc = o["increments"]
        if k:
            fem_times.append(fem_indentation(h, rtol, n_inc)[3]["wall_time_s"])
            felupe_times.append(felupe_indentation(built, depths, tol=rtol).wall_time)
    if numpy_kernel:
        out["fem_uniform_numpy_kernel"] = {
            "increments": numpy_inc, "wall_time_s_runs": numpy_times,
            "wall_time_s": min(numpy_times), "per_increment_s": min(numpy_times) / numpy_inc,
            "max_rel_force_difference_to_compiled": float(np.max(np.abs(numpy_forces / forces
                                                                          - 1)))}
    fixed = out["fem_uniform"]
    fixed["wall_time_s_runs"], fixed["wall_time_s"] = fem_times, min(fem_times)
    fixed["per_increment_s"] = fixed["wall_time_s"] / fixed["increments"]
    ref.wall_time = min(felupe_times)
    n = len(ref.iterations)
    out["felupe_uniform"] = {
        "increments": n, "newton_iterations": int(sum(ref.iterations)),
        "wall_time_s": ref.wall_time, "wall_time_s_runs": felupe_times,
        "per_increment_s": ref.wall_time / n,
        "normal_force_end_N_per_m": float(ref.normal_force[-1]),
        "max_rel_force_difference": float(np.max(np.abs(ref.normal_force / forces - 1)))}
    out["ratio_per_increment"] = out["felupe_uniform"]["per_increment_s"] / fixed[
        "per_increment_s"]
    out["ratio_felupe_uniform_vs_fem_adaptive_total"] = ref.wall_time / adaptive["wall_time_s"]
    if numpy_kernel:
        nk = out["fem_uniform_numpy_kernel"]
        out["ratio_per_increment_numpy_kernel"] = (out["felupe_uniform"]["per_increment_s"]
                                                   / nk["per_increment_s"])
        out["ratio_numpy_kernel_vs_compiled"] = nk["per_increment_s"] / fixed["per_increment_s"]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--surface-element", type=float, default=0.2e-6, help="m (default 0.2e-6)")
    p.add_argument("--sizes", type=float, nargs="*", default=[1e-6, 0.5e-6, 0.3e-6, 0.2e-6],
                   help="surface element sizes (m) for the per-iteration split")
    p.add_argument("--rtol", type=float, default=1e-8, help="relative residual tolerance")
    p.add_argument("--increments", type=int, default=20,
                   help="uniform increments to 0.4R for the fem/FElupe comparison")
    p.add_argument("--repeat", type=int, default=3,
                   help="alternating fem/FElupe runs of the uniform schedule (best of)")
    p.add_argument("--skip-felupe", action="store_true")
    p.add_argument("--json", help="write the results to this file")
    args = p.parse_args(argv)
    info = machine()
    try:
        import felupe

        info["felupe"] = felupe.__version__
    except ImportError:
        args.skip_felupe = True
    print(json.dumps(info))
    split = []
    print(f"{'h (um)':>7} {'DOFs':>7} {'assembly':>9} {'factor':>8} {'solve':>7} {'total':>7} s")
    for h in args.sizes:
        s = iteration_split(h)
        split.append(s)
        print(f"{h * 1e6:7.2f} {s['dofs']:7d} {s['assembly_s']:9.3f} {s['factorisation_s']:8.3f} "
              f"{s['solve_s']:7.3f} {s['iteration_s']:7.3f}", flush=True)
    full = full_indentation(args.surface_element, args.rtol, not args.skip_felupe,
                            args.increments, args.repeat)
    print(json.dumps(full, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps({"info": info, "split": split, "full": full},
                                              indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
