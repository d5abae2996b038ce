"""A real interface fit on virtual-lab files: truth runs, virtual instruments, batch, fit.

``python benchmarks/bench_fit_interface.py WORK --sigma 4.5e3 --delta-f 1.5e-6
--d-over-R 0.4 0.25 [--budget 40] [--initial N] [--jobs 2] [--level L] [--truth-level L]
[--max-wall-time S] [--step truth|lab|fit|all]``

Run again after a kill, it resumes the fit from ``WORK/fit/store``.

1. ``truth``: one fem run per d/R of the truth interface (the fit's own scene settings,
   :data:`SCENE`, stop after the peak), into ``WORK/truth_store``;
2. ``lab``: :func:`afmconfocal.virtual.write_virtual_lab` of those runs into ``WORK/lab``;
3. ``fit``: :func:`afmconfocal.fit.fit_interface` on ``WORK/lab`` (the batch analyses the
   files; nothing of the truth is passed in) into ``WORK/fit``; prints a table of the
   simulations used, the wall time and the errors of σ_max and W_ad.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from _common import machine_line, table_head

#: fem tables of the fit's scenes (and of the truth runs): the virtual-lab tests' small
#: 80 x 30 um substrate, stop after the peak.
SCENE = {
    "geometry": {"substrate_width": 80e-6, "substrate_thickness": 30e-6},
    "material": {"bulk_ratio": 2000},
    "loading": {"stop": "peak"},
    "mesh": {"growth": 1.25, "max_element": 3e-6, "fine_margin": 3e-6, "fine_depth": 5e-6},
    "solver": {"initial_increment": 0.2, "max_increment": 0.1, "rtol": 1e-4,
               "min_increment": 1e-9, "max_iterations": 20},
    "interface": {"tangent": "implex"},
    "damping": {"factor": 0.05, "max_scale": 64},
}


def truth(work: Path, sigma: float, delta_f: float, d_over_R: list[float], jobs: int,
          level: str) -> list[Path]:
    from afmconfocal.simulate import Effects, make_scene, run_scenes
    from afmconfocal.simulate.scenes import merge_scene
    from afmconfocal.simulate.store import SceneStore, scene_hash

    scenes = []
    for dr in d_over_R:
        sc = make_scene(d_over_R=dr, v=1e-6, effects=Effects(sigma_max=sigma, delta_f=delta_f),
                        level=level, slide_distance=20e-6, name=f"truth_dR{dr:g}")
        sc = merge_scene(sc, {**SCENE, "output": {"snapshot_interval": 0.5e-6}})
        scenes.append(sc)
    rep = run_scenes(scenes, work / "truth_store", jobs=jobs)
    print(f"truth: {rep.simulated} simulated, {rep.reused} reused, failed {rep.failed}, "
          f"{rep.wall_time_s:.1f} s", flush=True)
    store = SceneStore(work / "truth_store")
    out = []
    for sc in scenes:  # named result folders (the virtual lab names files by folder), with
        d = work / "truth" / sc["meta"]["name"]  # the scene without the store's meta table
        d.mkdir(parents=True, exist_ok=True)
        src = store.path(scene_hash(sc)).resolve()
        for name in ("summary.json", "history.csv", "result.h5"):
            if not (d / name).exists():
                (d / name).symlink_to(src / name)
        (d / "scene.json").write_text(json.dumps(
            {k: v for k, v in sc.items() if k != "meta"}, indent=1) + "\n")
        out.append(d)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("work", type=Path)
    ap.add_argument("--sigma", type=float, default=4.5e3)
    ap.add_argument("--delta-f", type=float, default=1.5e-6)
    ap.add_argument("--d-over-R", type=float, nargs="+", default=[0.4, 0.25])
    ap.add_argument("--budget", type=int, default=40)
    ap.add_argument("--initial", type=int, help="start interfaces (default: the FitConfig's)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--level", default="fast", help="accuracy level of the fit's scenes")
    ap.add_argument("--truth-level", help="level of the truth runs (default: --level; a "
                    "finer one puts the fit level's mesh error into the test)")
    ap.add_argument("--max-wall-time", type=float, default=300.0,
                    help="wall-time budget of one fit scene, s (a scene past it fails)")
    ap.add_argument("--model-error", type=float,
                    help="relative model error of a simulated force (default: the level's, "
                    "FitConfig.model_error)")
    ap.add_argument("--fit-dir", default="fit", help="output folder of the fit in WORK; the "
                    "scenes are stored in WORK/fit/store whatever it is")
    ap.add_argument("--step", choices=("truth", "lab", "fit", "all"), default="all")
    a = ap.parse_args()
    a.work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    runs = truth(a.work, a.sigma, a.delta_f, a.d_over_R, a.jobs, a.truth_level or a.level)
    if a.step in ("lab", "all"):
        from afmconfocal.virtual import write_virtual_lab

        t = time.perf_counter()
        write_virtual_lab(runs, a.work / "lab", seed=0)
        print(f"lab: {time.perf_counter() - t:.1f} s", flush=True)
    if a.step in ("fit", "all"):
        from afmconfocal.fit import FitConfig, fit_interface

        scene = {**SCENE, "solver": {**SCENE["solver"], "max_wall_time": a.max_wall_time}}
        cfg = FitConfig(level=a.level, budget=a.budget, jobs=a.jobs, scene=scene,
                        initial=a.initial, model_error=a.model_error,
                        sigma_max=(1.5e3, 15e3), delta_f=(0.5e-6, 4e-6))
        t = time.perf_counter()
        res = fit_interface(a.work / "lab", a.work / a.fit_dir, cfg,
                            store=a.work / "fit" / "store")
        wall = time.perf_counter() - t
        from afmconfocal.fit.report_section import write_section

        write_section(res, a.work / a.fit_dir, a.work / "fit" / "store",
                      truth=(a.sigma, a.delta_f))
        W_true = a.sigma * a.delta_f / 2
        b = res.best
        print(machine_line("bench_fit_interface", "machine shared by other sessions"))
        print(table_head("truth σ_max (kPa)", "truth W_ad (mJ/m²)", "fit σ_max (kPa)",
                         "fit W_ad (mJ/m²)", "σ_max error (%)", "W_ad error (%)",
                         "simulations", "interfaces", "wall time (s)", "truth in region"))
        print(f"| {a.sigma / 1e3:.3g} | {W_true * 1e3:.4g} | {b.sigma_max_Pa / 1e3:.4g} | "
              f"{b.W_ad_J_m2 * 1e3:.4g} | {100 * (b.sigma_max_Pa / a.sigma - 1):+.1f} | "
              f"{100 * (b.W_ad_J_m2 / W_true - 1):+.1f} | {res.simulations} | "
              f"{len(res.evaluations)} | {wall:.0f} | "
              f"{res.contains(a.sigma, a.delta_f)} |")
        print(json.dumps(res.statements, indent=1))
    print(f"total {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
