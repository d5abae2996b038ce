"""Benchmark of the substrate elements: Q1/P0 (``q1p0``) against the 1-point hybrid
element with hourglass control (``q1p0r``), in the same run.

Usage::

    python benchmarks/bench_fem_element.py [--part cost accuracy fold] [--repeat 5]

Parts (each prints a markdown table):

* ``cost``: one tangent + residual assembly of all items (``Model.evaluate``, median of
  ``--repeat``, single-threaded BLAS) on ``fem/scenes/paper_fig5_sigma5p5.toml`` at
  surface elements 0.4 and 0.25 um, and the ratio q1p0r / q1p0.
* ``accuracy``: Hertz line contact (depth 0.15 um, h = 0.08 um: fitted half-width and
  peak pressure against the Hertz values of the computed load) and the frictionless
  indentation to 0.4R (h = 0.5 um) against FElupe's Q1/P0 on the same mesh (when FElupe
  is installed), with increments, iterations, wall time per increment and iteration,
  and the hourglass energy fraction at the end (the indentations run ``--rounds`` times,
  interleaved, and the fastest counts).
* ``fold``: the coarse 8 kPa scene of tests/fem/test_fem_folds.py (h = 0.5 um, 80 x 30
  um, delta_f = 2 um) slid 16 um through its fold snap: outcome, nucleation, F_peak,
  hourglass energy fractions and cost (several minutes per element).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, median_ms, table_head

from fem.post.output import Recorder, summary  # noqa: E402
from fem.problem.scene import Scene, build, load_scene  # noqa: E402
from fem.solve.linsolve import single_threaded_blas  # noqa: E402
from fem.solve.solver import run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "fem" / "scenes" / "paper_fig5_sigma5p5.toml"
ELEMENTS = ("q1p0", "q1p0r")
R, MU = 8.5e-6, 1.89e3



def cost(repeat: int) -> None:
    print(table_head("h (um)", "element", "elements", "DOFs", "tangent + residual (ms)",
                     "residual (ms)", "ratio to q1p0 (tangent)"))
    for h in (0.4e-6, 0.25e-6):
        base = None
        for el in ELEMENTS:
            scene = load_scene(SCENE)
            scene.mesh["surface_element"] = h
            scene.mesh["element"] = el
            built = build(scene)
            model = built.model
            u = np.zeros(model.n_dofs)
            model.update(float(built.path.t_end) * 0.5)
            with single_threaded_blas():
                model.evaluate(u, matrix=True)
                t_k = median_ms(lambda: model.evaluate(u, matrix=True), repeat)  # noqa: B023
                t_r = median_ms(lambda: model.evaluate(u, matrix=False), repeat)  # noqa: B023
            base = base or t_k
            print(f"| {h * 1e6:g} | {el} | {built.mesh.n_cells} | {model.n_dofs} | {t_k:.1f} | "
                  f"{t_r:.1f} | {t_k / base:.2f} |", flush=True)


def _hertz(el: str) -> dict:
    scene = Scene.from_dict({
        "geometry": {"radius": R, "substrate_width": 200e-6, "substrate_thickness": 50e-6},
        "material": {"shear_modulus": MU, "bulk_ratio": 5000},
        "loading": {"depth": 0.15e-6, "approach_speed": 1e-6, "hold": 0.0,
                    "slide_speed": 1e-6, "slide_distance": 0.0},
        "mesh": {"surface_element": 0.08e-6, "fine_margin": 0.3e-6, "fine_depth": 1.5e-6,
                 "growth": 1.3, "element": el},
        "solver": {"initial_increment": 0.075, "max_increment": 0.075, "rtol": 1e-8},
    })
    b = build(scene)
    res = run(b.model, b.path, b.options)
    _, P = b.probe.line_force(res.u)
    a_h = np.sqrt(P * R / (np.pi * MU))
    x, p = b.probe.pressure(res.u)
    sel = p > 0.2 * p.max()
    slope, icpt = np.polyfit(x[sel] ** 2, p[sel] ** 2, 1)
    return {"a": np.sqrt(-icpt / slope) / a_h - 1, "p0": np.sqrt(icpt) / (2 * MU * a_h / R) - 1}


def _indent(el: str):
    scene = Scene.from_dict({
        "geometry": {"radius": R, "substrate_width": 200e-6, "substrate_thickness": 50e-6},
        "material": {"shear_modulus": MU, "bulk_ratio": 5000},
        "loading": {"depth": 0.4 * R, "approach_speed": 1e-6, "hold": 0.0, "slide_speed": 1e-6,
                    "slide_distance": 0.0},
        "mesh": {"surface_element": 0.5e-6, "growth": 1.3, "element": el},
        "solver": {"initial_increment": 0.17, "max_increment": 0.17, "rtol": 1e-8},
    })
    b = build(scene)
    depth, force = [], []

    def record(t, u, iterations):
        depth.append(R - b.path.position(t)[1])
        force.append(b.probe.line_force(u)[1])

    t0 = time.perf_counter()
    with single_threaded_blas():
        res = run(b.model, b.path, b.options, on_converged=record)
    wall = time.perf_counter() - t0
    e = b.solid.energies(res.u)
    return b, np.array(depth), np.array(force), res, wall, e["hourglass"] / e["strain"]


def accuracy(rounds: int = 2) -> None:
    try:
        import felupe  # noqa: F401

        from fem.apps.crosscheck import felupe_indentation
    except ImportError:
        felupe_indentation = None
    print(table_head("element", "Hertz a (%)", "Hertz p0 (%)", "FElupe F_n max dev (%)",
                     "F_n at 0.4R (mN/m)", "increments", "iterations", "ms / increment",
                     "ms / iteration", "hourglass / strain energy at 0.4R (%)"))
    ref = None
    # the indentation runs interleaved, ``rounds`` times each: the fastest wall time per
    # element (the machine may be shared)
    runs = {el: [] for el in ELEMENTS}
    for _ in range(rounds):
        for el in ELEMENTS:
            runs[el].append(_indent(el))
    for el in ELEMENTS:
        hz = _hertz(el)
        b, d, f, res, _, frac = runs[el][0]
        wall = min(r[4] for r in runs[el])
        if felupe_indentation is not None and ref is None:
            ref = felupe_indentation(b, d, tol=1e-8).normal_force
        dev = f"{100 * np.abs(f / ref - 1).max():.3f}" if ref is not None else "-"
        print(f"| {el} | {100 * hz['a']:+.2f} | {100 * hz['p0']:+.2f} | {dev} | "
              f"{1e3 * f[-1]:.4f} | {res.increments} | {res.newton_iterations} | "
              f"{1e3 * wall / res.increments:.0f} | {1e3 * wall / res.newton_iterations:.0f} | "
              f"{100 * frac:.2f} |", flush=True)


def fold(elements) -> None:
    print(table_head("element", "fold before peak", "nucleation x (um)", "fold at peak (um)",
                     "F_peak (nN)", "x_peak (um)", "hourglass max / at peak (%)", "increments",
                     "iterations", "cutbacks", "wall (s)", "ms / iteration"))
    for el in elements:
        d = {
            "geometry": {"radius": R, "substrate_width": 80e-6, "substrate_thickness": 30e-6},
            "material": {"shear_modulus": MU, "bulk_ratio": 2000},
            "loading": {"depth": 0.4 * R, "approach_speed": 1e-6, "hold": 17.0,
                        "slide_speed": 1e-6, "slide_distance": 16e-6},
            "mesh": {"surface_element": 0.5e-6, "growth": 1.25, "max_element": 3e-6,
                     "fine_margin": 3e-6, "fine_depth": 5e-6, "element": el},
            "interface": {"sigma_max": 8e3, "delta_f": 2e-6, "stiffness": 2e11},
            "damping": {"factor": 0.01},
            "solver": {"initial_increment": 0.2, "max_increment": 0.05, "rtol": 1e-4,
                       "min_increment": 1e-9, "max_iterations": 20},
        }
        sc = Scene.from_dict(d)
        b = build(sc)
        rec = Recorder(b)
        with single_threaded_blas():
            res = run(b.model, b.path, b.options, on_converged=rec)
        s = summary(b, res, rec)
        nuc = next((e["x_m"] for e in s.get("fold_events", []) if e["event"] == "nucleation"),
                   None)
        hg = (f"{100 * s['hourglass_energy_fraction_max']:.2f} / "
              f"{100 * (s['hourglass_energy_fraction_at_peak'] or 0):.2f}"
              if "hourglass_energy_fraction_max" in s else "-")
        print(f"| {el}{'' if res.success else ' (failed)'} | {s.get('fold_before_peak')} | "
              f"{'-' if nuc is None else f'{nuc * 1e6:.2f}'} | "
              f"{1e6 * (s.get('fold_size_at_peak_m') or 0):.2f} | {1e9 * s['F_peak_N']:.1f} | "
              f"{1e6 * s['x_peak_m']:.2f} | {hg} | {res.increments} | {res.newton_iterations} | "
              f"{res.cutbacks} | {res.wall_time:.0f} | "
              f"{1e3 * res.wall_time / max(res.newton_iterations, 1):.0f} |", flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", nargs="*", default=["cost", "accuracy"],
                   choices=["cost", "accuracy", "fold"])
    p.add_argument("--element", nargs="*", default=list(ELEMENTS), choices=list(ELEMENTS),
                   help="elements of the fold part")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--rounds", type=int, default=2, help="indentation runs per element")
    a = p.parse_args(argv)
    print(machine_line("bench_fem_element", ", ".join(a.part)))
    for part in a.part:
        print(f"\n## {part}\n")
        if part == "cost":
            cost(a.repeat)
        elif part == "accuracy":
            accuracy(a.rounds)
        else:
            fold(a.element)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
