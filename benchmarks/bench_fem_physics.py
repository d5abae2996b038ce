"""Benchmark of the fem physics (issue 5): fold / no-fold outcomes, F_peak, fold size
and wall time per scene and surface element size.

Usage::

    python benchmarks/bench_fem_physics.py fem/scenes/paper_fig5_sigma5p5.toml \\
        --h 0.4 0.25 0.2 --slide 12 [--width 200 --thickness 50] [--out DIR]

``--h`` in um overrides ``[mesh] surface_element``; ``--slide`` (um) the slide distance;
``--width``/``--thickness`` (um) the substrate (a narrower domain for quick looks).
Prints one table row per run (flushed) and writes ``summary.json``/``history.csv``
per run under ``--out`` when given.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, table_head

from fem.post.output import Recorder, summary, write_outputs  # noqa: E402
from fem.problem.scene import build, load_scene  # noqa: E402
from fem.solve.solver import run  # noqa: E402


def one(path: str, h_um: float | None, slide_um: float | None, width: float | None,
        thickness: float | None, out: str | None, overrides: dict) -> dict:
    scene = load_scene(path)
    d = scene.to_dict()
    if h_um is not None:
        d["mesh"]["surface_element"] = h_um * 1e-6
    if slide_um is not None:
        d["loading"]["slide_distance"] = slide_um * 1e-6
    if width is not None:
        d["geometry"]["substrate_width"] = width * 1e-6
    if thickness is not None:
        d["geometry"]["substrate_thickness"] = thickness * 1e-6
        d["mesh"].setdefault("max_element", min(3e-6, thickness * 1e-6 / 10))
    for key, value in overrides.items():
        table, name = key.split(".")
        d.setdefault(table, {})[name] = value
    scene = type(scene).from_dict(d, source=scene.source)
    built = build(scene)
    rec = Recorder(built, scene.output.snapshot_interval)
    t0 = time.perf_counter()
    res = run(built.model, built.path, built.options, on_converged=rec)
    wall = time.perf_counter() - t0
    if out:
        d = Path(out) / f"{Path(path).stem}_h{h_um}"
        s = write_outputs(d, built, res, rec)
    else:
        s = summary(built, res, rec)
    s["wall_time_s"] = wall
    s["h_um"] = built.mesh.h_min * 1e6
    s["dofs"] = built.mesh.n_dofs
    return s


def _fmt(v, scale=1.0, digits=3):
    return "-" if v is None else f"{v * scale:.{digits}g}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenes", nargs="+")
    p.add_argument("--h", type=float, nargs="*", default=[None])
    p.add_argument("--slide", type=float)
    p.add_argument("--width", type=float)
    p.add_argument("--thickness", type=float)
    p.add_argument("--out")
    p.add_argument("--set", nargs="*", default=[], metavar="TABLE.KEY=VALUE",
                   help="scene overrides, e.g. interface.sigma_max=4e3")
    a = p.parse_args(argv)
    overrides = {k: json.loads(v) for k, v in (s.split("=", 1) for s in a.set)}
    print(machine_line("bench_fem_physics"))
    print(table_head("scene", "h (um)", "DOFs", "fold", "fold size (um)", "nucleation x (um)",
                     "release x (um)", "F_peak (nN)", "x_peak (um)", "damping frac", "status",
                     "wall (s)"))
    for scene in a.scenes:
        for h in a.h:
            s = one(scene, h, a.slide, a.width, a.thickness, a.out, overrides)
            print(f"| {Path(scene).stem} | {s['h_um']:.3g} | {s['dofs']} | "
                  f"{'yes' if s.get('fold_detected') else 'no'} | "
                  f"{_fmt(s.get('fold_size_max_m'), 1e6)} | "
                  f"{_fmt(s.get('fold_nucleation_x_m'), 1e6)} | "
                  f"{_fmt(s.get('fold_release_x_m'), 1e6)} | {_fmt(s['F_peak_N'], 1e9)} | "
                  f"{_fmt(s['x_peak_m'], 1e6)} | {_fmt(s.get('damping_energy_fraction'), 1, 2)} | "
                  f"{'ok' if s['success'] else 'stopped'} | {s['wall_time_s']:.0f} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
