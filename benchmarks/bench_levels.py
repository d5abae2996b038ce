"""What each accuracy level costs and how far it is from a fine reference (issue 22).

Two steps (the runs are cached by scene hash in ``--store``, so a rerun only adds what is
missing; an interrupted run resumes):

``python benchmarks/bench_levels.py run --store DIR [--jobs 2] [--budget S]``
    simulates the reference set (two scenes at the reference element size with mesh
    shifts, each level with mesh shifts) and the check set (four scenes outside it: other
    d/R, v, σ_max, δ_f; each level and the reference size, unshifted), cheapest first.

``python benchmarks/bench_levels.py table --store DIR [--json afmconfocal/simulate/levels.json]``
    prints the level table (errors against the reference median, spread over shifts,
    wall time, DOFs, Newton iterations), the pass/fail of every level's claimed errors on
    the check scenes and of ``level = "auto"``, and writes the levels JSON.

Scenes: the virtual lab's kind (``docs/notes/virtual.md``): R = 8.5 µm on an 80 × 30 µm
elastic substrate (μ = 1.89 kPa), cohesive interface (δ_f = 2 µm unless given), damping
0.05, stop after the peak, solver rtol 1e-4 (the paper scenes' setting). SI units inside.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from _common import machine, machine_line, table_head

from afmconfocal.simulate import Effects, make_scene, run_scenes
from afmconfocal.simulate.scenes import merge_scene
from afmconfocal.simulate.store import SceneStore, scene_hash

#: Reference element size (m) and its mesh shifts (fractions of an element).
REF_H = 0.25e-6
REF_SHIFTS = (0.0, 0.5)
#: Element size (m) of each measured level, and the shifts of its reference-scene runs.
LEVEL_H = {"fast": 1.0e-6, "folds": 0.5e-6, "standard": 0.4e-6}
LEVEL_SHIFTS = (0.0, 0.25, 0.5)

#: name → (role, d/R, v m/s, σ_max Pa, δ_f m, slide distance m)
SCENES: dict[str, tuple[str, float, float, float, float, float]] = {
    "ref_nofold": ("reference", 0.4, 1e-6, 2.5e3, 2e-6, 10e-6),
    "ref_fold": ("reference", 0.4, 1e-6, 8e3, 2e-6, 20e-6),
    "chk_dR0.2": ("check", 0.2, 1e-6, 2.5e3, 2e-6, 10e-6),
    "chk_v3": ("check", 0.4, 3e-6, 2.5e3, 2e-6, 10e-6),
    "chk_sigma4_dR0.3": ("check", 0.3, 1e-6, 4e3, 2e-6, 12e-6),
    "chk_df1_sigma5": ("check", 0.4, 1e-6, 5e3, 1e-6, 12e-6),
}

#: Hold (s): the substrate is elastic, so a hold changes nothing but the cost
HOLD = 1.0
#: Scenes that fold (too costly at the reference size on the shared machine: their finest
#: run is the 0.4 µm one, and the fold reference is the cited paper-box ensemble)
FOLDING = ("ref_fold",)

#: fem tables of every bench scene (the virtual lab's settings, tests/virtual/conftest.py)
COMMON = {
    "material": {"bulk_ratio": 2000},
    "loading": {"stop": "peak"},
    "mesh": {"growth": 1.25, "max_element": 3e-6, "fine_margin": 3e-6, "fine_depth": 5e-6},
    "solver": {"initial_increment": 0.2, "max_increment": 0.1, "rtol": 1e-4,
               "min_increment": 1e-9, "max_iterations": 20, "max_wall_time": 2400},
    "interface": {"tangent": "implex"},
    "damping": {"max_scale": 64},
}


def bench_scene(name: str, h: float, shift: float = 0.0) -> dict:
    """The scene ``name`` at element size ``h`` (m), moved by ``shift`` elements."""
    role, dr, v, sigma, delta_f, slide = SCENES[name]
    sc = make_scene(d_over_R=dr, v=v, effects=Effects(sigma_max=sigma, delta_f=delta_f,
                                                      damping=0.05),
                    level="fast", slide_distance=slide, substrate_width=80e-6, hold=HOLD,
                    substrate_thickness=30e-6, name=name)
    sc = merge_scene(sc, COMMON, source=f"bench scene {name}")
    sc["mesh"]["surface_element"] = h
    sc["mesh"]["shift"] = shift * h
    sc["meta"].update(level=None, surface_element_m=h, mesh_shift_elements=shift,
                      bench_role=role)
    return sc


def plan() -> list[dict]:
    """Every run of the benchmark, cheapest (coarsest, non-folding) first."""
    runs = []
    for name, (role, *_rest) in SCENES.items():
        for h in LEVEL_H.values():
            for s in (LEVEL_SHIFTS if role == "reference" else (0.0,)):
                runs.append(bench_scene(name, h, s))
        if name in FOLDING:
            continue
        for s in (REF_SHIFTS if role == "reference" else (0.0,)):
            runs.append(bench_scene(name, REF_H, s))
    return sorted(runs, key=_tier)


def _tier(sc: dict) -> tuple:
    """Order of the runs: what the table needs most, at the least cost, first."""
    m = sc["meta"]
    h, s = m["surface_element_m"], m["mesh_shift_elements"]
    fold = m["name"] in FOLDING
    if s == 0 and (h >= 0.95e-6 or (h >= 0.45e-6 and not fold)):
        tier = 0
    elif h == REF_H and s == 0:
        tier = 1
    elif not fold and (s == 0 or h >= 0.95e-6):
        tier = 2
    elif fold and h >= 0.45e-6 and s in (0.0, 0.5):
        tier = 3
    elif h == REF_H:
        tier = 4
    elif s == 0.5 or s == 0:
        tier = 5
    else:
        tier = 6
    return (tier, fold, -h)


def cmd_run(args) -> int:
    runs = plan()
    print(machine_line("bench_levels run", f"{len(runs)} runs, store {args.store}"))
    t0 = time.perf_counter()
    for sc in runs[args.part::args.parts]:
        if args.budget and time.perf_counter() - t0 > args.budget:
            print("budget spent; stopping (rerun to resume)")
            break
        m = sc["meta"]
        t = time.perf_counter()
        rep = run_scenes([sc], args.store, jobs=1)
        s = next(iter(rep.summaries.values()), {})
        print(f"{m['name']:24s} h={m['surface_element_m'] * 1e6:.2f} shift="
              f"{m['mesh_shift_elements']:.3f} F_peak={(s.get('F_peak_N') or 0) * 1e9:8.1f} nN"
              f" fold={s.get('fold_before_peak')} newton={s.get('newton_iterations')} "
              f"{time.perf_counter() - t:.0f} s {'reused' if rep.reused else ''}"
              f"{rep.failed or ''}", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--store", type=Path, required=True)
    r.add_argument("--part", type=int, default=0, help="run every PARTS-th from PART")
    r.add_argument("--parts", type=int, default=1)
    r.add_argument("--budget", type=float, default=0.0, help="stop starting runs after S s")
    t = sub.add_parser("table")
    t.add_argument("--store", type=Path, required=True)
    t.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    return cmd_run(args) if args.cmd == "run" else cmd_table(args)


def cmd_table(args) -> int:  # filled in below
    raise NotImplementedError


if __name__ == "__main__":
    sys.exit(main())
