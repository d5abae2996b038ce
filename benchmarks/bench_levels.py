"""What each accuracy level costs and how far it is from a fine reference (issue 22).

Heavy (about an hour of two shared cores): a benchmark, not a test.

Two steps (the runs are cached by scene hash in ``--store``, so a rerun only adds what is
missing; an interrupted run resumes):

``python benchmarks/bench_levels.py run --store DIR [--jobs 2] [--budget S]``
    simulates the reference set (six scenes at the reference element size with mesh
    shifts, each level with mesh shifts on two of them, unshifted on four), the check
    set (four scenes outside it: other d/R, v, σ_max, δ_f) and the test set (two more,
    held out from the claims and from the choice of ``level = "auto"``; each level
    unshifted, the reference size with its mesh shifts, so that a scene's reference
    outcome is known to be unanimous or not), every scene also at the ensemble shifts
    (``ENSEMBLE_SHIFTS``) of the sizes ``ENSEMBLE_H``, cheapest first.

``python benchmarks/bench_levels.py table --store DIR [--json afmconfocal/simulate/levels.json]``
    prints the level table (errors against the reference median, spread over shifts,
    wall time, DOFs, Newton iterations), the pass/fail of every level's claimed errors on
    the check and test scenes, the ensemble levels (``<level>_ensemble``: the median over
    the ensemble shifts), ``level = "auto"`` judged on the test scenes, and writes the
    levels JSON.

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
from afmconfocal.workflow.accuracy import peak_reached

#: Reference element size (m) and its mesh shifts (fractions of an element).
REF_H = 0.2e-6
REF_SHIFTS = (0.0, 0.5)
#: Element size (m) of each measured level, and the shifts of its reference-scene runs.
LEVEL_H = {"fast": 1.0e-6, "folds": 0.5e-6, "standard": 0.4e-6, "fine": 0.3e-6,
           "precise": 0.25e-6}
LEVEL_SHIFTS = (0.0, 0.25, 0.5)

#: name → (role, d/R, v m/s, σ_max Pa, δ_f m, slide distance m). The reference set holds
#: the two session-11 scenes (mesh shifts at every size) and, since session 13, the four
#: scenes that were its check set then (unshifted at each level, two shifts at the reference
#: size): among them δ_f = 1 µm, whose 1.5 µm cohesive zone the first two did not span. The
#: check set is four new scenes inside that measured range (cohesive zone ≥ 1.5 µm).
SCENES: dict[str, tuple[str, float, float, float, float, float]] = {
    "ref_nofold": ("reference", 0.4, 1e-6, 2.5e3, 2e-6, 10e-6),
    "ref_fold": ("reference", 0.4, 1e-6, 8e3, 2e-6, 20e-6),
    "chk_dR0.2": ("reference", 0.2, 1e-6, 2.5e3, 2e-6, 10e-6),
    "chk_v3": ("reference", 0.4, 3e-6, 2.5e3, 2e-6, 10e-6),
    "chk_sigma4_dR0.3": ("reference", 0.3, 1e-6, 4e3, 2e-6, 12e-6),
    "chk_df1_sigma5": ("reference", 0.4, 1e-6, 5e3, 1e-6, 12e-6),
    "chk13_dR0.35_sigma3": ("check", 0.35, 1e-6, 3e3, 2e-6, 10e-6),
    "chk13_v2_sigma4_df1.5": ("check", 0.4, 2e-6, 4e3, 1.5e-6, 12e-6),
    "chk13_dR0.25_sigma6_df1.5": ("check", 0.25, 1e-6, 6e3, 1.5e-6, 12e-6),
    "chk13_sigma6_df1.2": ("check", 0.4, 1e-6, 6e3, 1.2e-6, 14e-6),
    # session 14: held out from the claims and from the choice of level = "auto" alike
    "tst14_dR0.3_sigma5_df1.6": ("test", 0.3, 1e-6, 5e3, 1.6e-6, 14e-6),
    "tst14_v1.5_sigma3.5": ("test", 0.4, 1.5e-6, 3.5e3, 2e-6, 12e-6),
}
#: Reference scenes run unshifted at each level (the session-11 check scenes): name → shifts
#: of their level runs
LEVEL_SHIFTS_OF = {n: (0.0,) for n in ("chk_dR0.2", "chk_v3", "chk_sigma4_dR0.3",
                                       "chk_df1_sigma5")}
#: Element sizes (m) run with the ensemble's mesh shifts on every scene, reference and check
#: (session 14: claims for the median of an ensemble of runs, not for a single run)
ENSEMBLE_H = (0.3e-6, 0.25e-6)
ENSEMBLE_SHIFTS = (0.0, 0.5)

#: Hold (s): the substrate is elastic, so a hold changes nothing but the cost
HOLD = 1.0
#: Scenes that fold: the costliest, run at the reference size last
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
            shifts = set(LEVEL_SHIFTS_OF.get(name, LEVEL_SHIFTS) if role == "reference"
                         else (0.0,))
            if h in ENSEMBLE_H:
                shifts |= set(ENSEMBLE_SHIFTS)
            for s in sorted(shifts):
                runs.append(bench_scene(name, h, s))
        for s in REF_SHIFTS:  # a check scene's reference too: is its outcome unanimous?
            runs.append(bench_scene(name, REF_H, s))
    return sorted(runs, key=_tier)


def _tier(sc: dict) -> tuple:
    """Order of the runs: what the table needs most, at the least cost, first."""
    m = sc["meta"]
    h, s = m["surface_element_m"], m["mesh_shift_elements"]
    fold = m["name"] in FOLDING
    if s == 0 and (h >= 0.95e-6 or (h >= 0.45e-6 and not fold)):
        tier = 0
    elif h == REF_H and s == 0 and not fold:
        tier = 1
    elif not fold and (s == 0 or h >= 0.95e-6):
        tier = 2
    elif fold and h >= 0.45e-6 and s in (0.0, 0.5):
        tier = 3
    elif h == REF_H and not fold:
        tier = 4
    elif (s == 0.5 or s == 0) and h != REF_H:
        tier = 5
    elif h != REF_H:
        tier = 6
    else:
        tier = 7
    return (tier, fold, -h)


def cmd_run(args) -> int:
    runs = plan()
    print(machine_line("bench_levels run", f"{len(runs)} runs, store {args.store}"))
    t0 = time.perf_counter()
    if args.only or args.h:
        runs = [sc for sc in runs if (not args.only or sc["meta"]["name"] == args.only)
                and (args.h is None or abs(sc["meta"]["surface_element_m"] - args.h) < 1e-12)
                and (args.shift is None or sc["meta"]["mesh_shift_elements"] == args.shift)]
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


#: The levels (name → surface element m, rtol, guarantee); errors come from the runs.
LEVEL_DEFS = {
    "fast": (1.0e-6, 1e-6, "quick looks: F_peak and x_peak within the errors stated"),
    "folds": (0.5e-6, 1e-8, "the cheapest level that classifies folds (fold / no fold "
                            "at the peak as the reference) on the reference set"),
    "fine": (0.3e-6, 1e-8, "F_peak within the errors stated at the least cost below the "
                           "converged mesh; folds classified"),
    "standard": (0.4e-6, 1e-8, "comparisons: F_peak within the errors stated, folds "
                               "classified"),
    "precise": (0.25e-6, 1e-8, "close to the converged mesh at less cost: F_peak within the "
                               "errors stated; folds classified"),
    "converged": (0.2e-6, 1e-9, "the paper's mesh; in the paper box F_peak is converged to "
                                "about ±10 % (the spread over mesh shifts), not better"),
}
#: The paper-box evidence (docs/benchmarks.md, "fem physics", sessions 8-9: the 5.5 kPa
#: folding scene of pipelines/mesh_sensitivity.toml, four mesh shifts per size; nN, µm)
PAPER_BOX = {
    "source": "docs/benchmarks.md, fem physics, 2026-12-17 (sessions 8-9): the 5.5 kPa "
              "folding scene of pipelines/mesh_sensitivity.toml (200 x 50 um), [mesh] shift "
              "0, 1/8, 1/4, 3/8 of an element",
    "sizes_um": {
        "0.4": {"F_peak_nN": [712.0, 715.7, 789.1, 762.2], "F_peak_median_nN": 714.7,
                "fold_at_peak_um_range": [1.19, 5.67], "fold_at_peak_median_um": 2.15,
                "nucleation_median_um": 8.44, "fold_before_peak": "4 of 4",
                "wall_to_peak_s": [84, 92]},
        "0.25": {"F_peak_range_nN": [590.9, 637.4], "F_peak_median_nN": 595.4,
                 "fold_at_peak_um_range": [1.73, 4.30], "fold_at_peak_median_um": 2.66,
                 "nucleation_median_um": 6.83, "fold_before_peak": "4 of 4"},
        "0.2": {"F_peak_nN": [620.3, 578.3, 676.8, 678.8], "F_peak_median_nN": 648.6,
                "fold_at_peak_um": [2.78, 2.04, 1.55, 1.56], "fold_at_peak_median_um": 1.80,
                "nucleation_median_um": 5.93, "fold_before_peak": "4 of 4",
                "wall_to_peak_s": [907, 1166]},
    },
    "W_ad15": "Fig. 5e's W_ad 15 mJ/m² point: 3 of 4 shifts fold before the peak at 0.4 and "
              "at 0.25 um: the outcome there is decided by where the nodes lie, at every size",
}


#: Fold outcomes cited from the paper box (every shift agrees with the 0.2 µm ensemble; the
#: fold threshold 2h is below its 1.55–2.78 µm fold at the peak)
CITED_FOLDS = {"standard": "paper box 4 of 4 fold as at 0.2 µm (cited)",
               "converged": "paper box 4 of 4 fold (cited)"}


def cohesive_zone_m(name: str) -> float:
    """Length of the cohesive zone E*·δ_f/σ_max (m; E* = 4μ, plane strain, incompressible):
    how many elements resolve the interface's softening is l / h."""
    _role, _dr, _v, sigma, delta_f, _slide = SCENES[name]
    return 4 * 1.89e3 * delta_f / sigma


def _load(store: Path) -> dict[str, dict[float, dict[float, dict]]]:
    """name → h → shift → summary (with ``peak_reached``) of every finished run."""
    import pandas as pd

    st = SceneStore(store)
    out: dict = {}
    for sc in plan():
        h = scene_hash(sc)
        if not st.done(h):
            continue
        s = dict(st.summary(h))
        if s.get("success") is False or s.get("F_peak_N") is None:
            continue
        x = pd.read_csv(st.path(h) / "history.csv", usecols=["x_m"]).x_m
        s["peak_reached"] = peak_reached(s, x.to_numpy())
        m = sc["meta"]
        out.setdefault(m["name"], {}).setdefault(m["surface_element_m"], {})[
            m["mesh_shift_elements"]] = s
    return out


def _fold(s: dict) -> bool:
    return bool(s.get("fold_before_peak"))


def _fsize(s: dict) -> float:
    return float(s.get("fold_size_at_peak_m") or 0.0) if _fold(s) else 0.0


def _reference(runs: dict[float, dict[float, dict]]) -> tuple[float, dict] | None:
    """(h, summary of the ensemble) of the finest size with a finished run."""
    if not runs:
        return None
    h = min(runs)
    ens = list(runs[h].values())
    folds = {_fold(s) for s in ens}
    return h, {"h_m": h, "shifts": sorted(runs[h]), "n": len(ens),
               "F_peak_N": statistics.median(s["F_peak_N"] for s in ens),
               "x_peak_m": statistics.median(s["x_peak_m"] for s in ens),
               "F_peak_range_N": [min(s["F_peak_N"] for s in ens),
                                  max(s["F_peak_N"] for s in ens)],
               "fold_before_peak": folds.pop() if len(folds) == 1 else None,
               "fold_size_at_peak_m": statistics.median(_fsize(s) for s in ens),
               "fold_nucleation_x_m": [s.get("fold_nucleation_x_m") for s in ens],
               "peak_reached": all(s["peak_reached"] for s in ens)}


def fold_threshold_m(h: float) -> float:
    """fem's fold threshold at element size ``h`` (m): max(0.5 µm, 2 h)."""
    return max(0.5e-6, 2 * h)


def _ref_outcome(r: dict, h: float) -> bool | None:
    """The reference's fold outcome where a level of element size ``h`` can state it; None
    where the ensemble is mixed or its fold at the peak is smaller than that level's fold
    threshold (no claim either way: the level states folds of at least its threshold)."""
    if r["fold_before_peak"] is None:
        return None
    if r["fold_before_peak"] and r["fold_size_at_peak_m"] < fold_threshold_m(h):
        return None
    return bool(r["fold_before_peak"])


def _errors(data: dict, h: float, names) -> dict:
    """The worst single-run errors of size ``h`` over the scenes ``names`` against their
    references (where finer than ``h``), and its spread over shifts and cost (median of
    the unshifted runs) on every one of them run at ``h``."""
    err = {"F_peak": [], "x_peak": [], "fold_size_m": [], "spread_F": [], "spread_x": [],
           "fold_agrees": [], "fold_refs": set(), "wall": [], "dofs": [],
           "newton": [], "scenes": []}
    for name in names:
        if h not in data.get(name, {}):
            continue
        runs = list(data[name][h].values())
        # cost and spread on every reference scene run at h (its reference or not)
        s0 = data[name][h].get(0.0, runs[0])
        err["wall"].append(s0["wall_time_s"])
        err["dofs"].append(s0["dofs"])
        err["newton"].append(s0["newton_iterations"])
        F = [s["F_peak_N"] for s in runs]
        X = [s["x_peak_m"] for s in runs]
        if len(runs) > 1:
            err["spread_F"].append((max(F) - min(F)) / 2 / statistics.median(F))
            err["spread_x"].append((max(X) - min(X)) / 2 / statistics.median(X))
        ref = _reference(data[name])
        if ref[0] >= h:  # h is this scene's reference: no error to measure
            continue
        r = ref[1]
        err["scenes"].append(name)
        for s in runs:
            err["F_peak"].append(abs(s["F_peak_N"] / r["F_peak_N"] - 1))
            err["x_peak"].append(abs(s["x_peak_m"] / r["x_peak_m"] - 1))
            err["fold_size_m"].append(abs(_fsize(s) - r["fold_size_at_peak_m"]))
            want = _ref_outcome(r, h)
            if want is not None:
                err["fold_agrees"].append(_fold(s) == want)
                err["fold_refs"].add(want)
    return err


def _run_row(s: dict) -> dict:
    """The small summary of one run kept in the levels file (SI units)."""
    return {k: s.get(k) for k in ("F_peak_N", "x_peak_m", "fold_before_peak",
                                  "fold_size_at_peak_m", "fold_nucleation_x_m", "peak_reached",
                                  "wall_time_s", "wall_time_to_peak_s", "dofs",
                                  "newton_iterations", "increments")}


def _ensemble(runs: dict[float, dict[float, dict]], h: float) -> dict | None:
    """The median over :data:`ENSEMBLE_SHIFTS` of the runs at size ``h`` (None unless
    every shift finished): ``F_peak_N``, ``x_peak_m``, the members' fold outcomes."""
    at = next((v for k, v in runs.items() if abs(k - h) < 1e-12), {})
    if not all(s in at for s in ENSEMBLE_SHIFTS):
        return None
    mem = [at[s] for s in ENSEMBLE_SHIFTS]
    folds = {_fold(s) for s in mem}
    return {"F_peak_N": statistics.median(s["F_peak_N"] for s in mem),
            "x_peak_m": statistics.median(s["x_peak_m"] for s in mem),
            "fold_before_peak": folds.pop() if len(folds) == 1 else None}


def _outside_row(name: str, level: str, runs: list[dict], r: dict, h: float,
                 claim: dict, classifies: bool) -> dict:
    """One scene outside the reference set at one level: the worst of ``runs`` against
    the reference ``r`` and the claimed errors ``claim`` (fractions)."""
    eF = max(abs(s["F_peak_N"] / r["F_peak_N"] - 1) for s in runs)
    ex = max(abs(s["x_peak_m"] / r["x_peak_m"] - 1) for s in runs)
    want = _ref_outcome(r, h)
    got = [s.get("fold_before_peak") for s in runs]
    fa = (all(g is not None and bool(g) == want for g in got)
          if classifies and want is not None else None)
    return {"scene": name, "level": level, "runs": len(runs),
            "cohesive_zone_per_h": cohesive_zone_m(name) / h, "F_peak_error": eF,
            "x_peak_error": ex, "fold_agrees": fa,
            "pass": eF <= claim["F_peak"] and ex <= claim["x_peak"] and fa is not False}


def _held(rows: list[dict]) -> dict:
    """How claims held on ``rows`` (:func:`_outside_row`)."""
    return {"scenes": len(rows), "passed": sum(r["pass"] for r in rows),
            "F_peak_max": max(r["F_peak_error"] for r in rows),
            "x_peak_max": max(r["x_peak_error"] for r in rows),
            "fold_disagrees": sum(r["fold_agrees"] is False for r in rows)}


def _cell(held: dict) -> str:
    """"passed of scenes | largest F_peak error (%)" of :func:`_held` ("– | –": none)."""
    return (f"{held['passed']} of {held['scenes']} | {100 * held['F_peak_max']:.1f}" if held
            else "– | –")


def _work(lv: dict) -> float:
    """A level's machine-independent cost (:attr:`Level.work`: DOFs × Newton iterations ×
    runs) from its entry of the levels file; 0 where not measured."""
    from afmconfocal.simulate.levels import _level

    return _level("bench", lv, "bench").work or 0.0


def _scene_errors(rows: list[dict], level: str, tol: float) -> dict:
    """scene → F_peak error and pass (within ``tol``) of ``level``'s rows."""
    return {r["scene"]: {"F_peak_error": r["F_peak_error"], "pass": r["F_peak_error"] <= tol}
            for r in rows if r["level"] == level}


def _mx(v):
    return max(v) if v else None


def cmd_table(args) -> int:
    data = _load(args.store)
    refs = [n for n, v in SCENES.items() if v[0] == "reference"]
    checks = [n for n, v in SCENES.items() if v[0] == "check"]
    tests = [n for n, v in SCENES.items() if v[0] == "test"]
    print(machine_line("bench_levels table", f"store {args.store}; machine shared by ~6 "
                       "sessions: wall times are upper bounds"))
    print("\nReference set (finest finished size, median over mesh shifts):\n")
    print(table_head("scene", "role", "d/R", "v (µm/s)", "σ_max (kPa)", "δ_f (µm)",
                     "cohesive zone E*δ_f/σ_max (µm)", "ref h (µm)", "shifts", "F_peak (nN)",
                     "F_peak range (nN)",
                     "x_peak (µm)", "fold before peak", "fold at peak (µm)"))
    reference = {}
    for name, (role, dr, v, sig, df, _slide) in SCENES.items():
        ref = _reference(data.get(name, {}))
        if ref is None:
            print(f"| {name} | {role} | not run | | | | | | | | | | | |")
            continue
        r = ref[1]
        reference[name] = {"role": role, "d_over_R": dr, "v_m_per_s": v, "sigma_max_Pa": sig,
                           "delta_f_m": df, "cohesive_zone_m": cohesive_zone_m(name), **r}
        fold = {True: "yes", False: "no", None: "mixed"}[r["fold_before_peak"]]
        print(f"| {name} | {role} | {dr} | {v * 1e6:g} | {sig / 1e3:g} | {df * 1e6:g} | "
              f"{cohesive_zone_m(name) * 1e6:.1f} | {r['h_m'] * 1e6:g} | {len(r['shifts'])} | "
              f"{r['F_peak_N'] * 1e9:.1f} | "
              f"{r['F_peak_range_N'][0] * 1e9:.1f}–{r['F_peak_range_N'][1] * 1e9:.1f} | "
              f"{r['x_peak_m'] * 1e6:.2f} | {fold} | {r['fold_size_at_peak_m'] * 1e6:.2f} |")
    levels_out = {}
    print("\nLevels against the reference set (worst single run over the mesh shifts):\n")
    print(table_head("level", "h (µm)", "scenes", "F_peak error (%)", "x_peak error (%)",
                     "fold outcome agrees", "fold size error (µm)",
                     "F_peak spread over shifts (± %)", "wall time (s)", "DOFs",
                     "Newton iterations", "classifies folds"))
    for name, (h, rtol, guarantee) in sorted(LEVEL_DEFS.items(), key=lambda kv: -kv[1][0]):
        e = _errors(data, h, refs)
        agrees = e["fold_agrees"]
        cited = CITED_FOLDS.get(name)
        # classifies folds: every run agrees with every unanimous reference outcome (not
        # judged where the reference's fold at the peak is below the level's fold threshold
        # max(0.5 µm, 2h): the level states folds of at least that size), and fold and no
        # fold are both among them (a cited paper-box ensemble may give the fold)
        outcomes = e["fold_refs"] | ({True} if cited else set())
        folds = bool(agrees) and all(agrees) and outcomes == {True, False}
        measured = bool(e["scenes"])
        lv = {"surface_element_m": h, "rtol": rtol, "classifies_folds": folds,
              "guarantee": guarantee,
              "errors": {"F_peak": _mx(e["F_peak"]), "x_peak": _mx(e["x_peak"]),
                         "fold_size_m": _mx(e["fold_size_m"])},
              "spread": {"F_peak": _mx(e["spread_F"]), "x_peak": _mx(e["spread_x"])},
              "cost": {"wall_time_s": statistics.median(e["wall"]) if e["wall"] else None,
                       "dofs": int(statistics.median(e["dofs"])) if e["dofs"] else None,
                       "newton_iterations": int(statistics.median(e["newton"]))
                       if e["newton"] else None},
              "evidence": "measured" if measured else "cited",
              # the errors were measured on scenes whose cohesive zone spans at least this
              # many elements; a scene with fewer lies outside the measured range
              "cohesive_zone_elements_min": min((cohesive_zone_m(n) / h for n in e["scenes"]),
                                                default=None),
              "scenes": e["scenes"],
              "fold_outcome_agreement": (f"{sum(agrees)} of {len(agrees)}" if agrees else "–")
              + (f"; {cited}" if cited else "")}
        if name == "converged" and h == REF_H:
            lv["note"] = ("the reference set's own element size (its errors are not measured "
                          "against a finer mesh; its spread over the reference's mesh shifts "
                          "is); in the paper box its F_peak spreads 578–679 nN (±8 %) over four "
                          "mesh shifts, every shift folds before the peak, fold at the peak "
                          "1.55–2.78 µm: " + PAPER_BOX["source"])
            if lv["spread"]["F_peak"] is None:
                lv["spread"] = {"F_peak": 0.078, "x_peak": None}
            lv["classifies_folds"] = True  # the reference itself
        if not lv["classifies_folds"]:
            lv["guarantee"] = (guarantee.split(";")[0] if name != "folds" else
                               "meant to classify folds at the least cost") + (
                "; does NOT classify folds (measured)")
        levels_out[name] = lv
        c = lv["cost"]

        def f(v, k=100, fmt=".1f"):
            return "–" if v is None else format(k * v, fmt)

        print(f"| {name} | {h * 1e6:g} | {len(e['scenes'])} | {f(lv['errors']['F_peak'])} | "
              f"{f(lv['errors']['x_peak'])} | {lv['fold_outcome_agreement'] or '–'} | "
              f"{f(lv['errors']['fold_size_m'], 1e6, '.2f')} | "
              f"{f(lv['spread']['F_peak'])} | {f(c['wall_time_s'], 1, '.0f')} | "
              f"{c['dofs'] or '–'} | {c['newton_iterations'] or '–'} | "
              f"{'yes' if lv['classifies_folds'] else 'no'} |")
    # the claims on scenes outside the reference set, against the finest size run there:
    # every run of a level there (each mesh shift) must be within the level's claims
    print("\nClaims on scenes outside the reference set (against the reference size; the "
          "worst run over the level's mesh shifts there):\n")
    print(table_head("scene", "set", "level", "runs", "cohesive zone / h", "F_peak error (%)",
                     "claimed (%)", "x_peak error (%)", "claimed (%)", "fold agrees", "pass"))
    check_rows, test_rows = [], []
    for name in checks + tests:
        ref = _reference(data.get(name, {}))
        if ref is None or ref[0] > REF_H:
            continue
        r = ref[1]
        for lname, lv in levels_out.items():
            h = lv["surface_element_m"]
            if h not in data[name] or lv["errors"]["F_peak"] is None:
                continue
            row = _outside_row(name, lname, list(data[name][h].values()), r, h,
                               lv["errors"], lv["classifies_folds"])
            (check_rows if name in checks else test_rows).append(row)
            print(f"| {name} | {SCENES[name][0]} | {lname} | {row['runs']} | "
                  f"{row['cohesive_zone_per_h']:.1f} | {100 * row['F_peak_error']:.1f} | "
                  f"{100 * lv['errors']['F_peak']:.1f} | {100 * row['x_peak_error']:.1f} | "
                  f"{100 * lv['errors']['x_peak']:.1f} | "
                  f"{'–' if row['fold_agrees'] is None else row['fold_agrees']} | "
                  f"{'PASS' if row['pass'] else 'FAIL'} |")
    # how each level's claims held outside the reference set, kept with the level
    for lname, lv in levels_out.items():
        for key, rows in (("checked", check_rows), ("tested", test_rows)):
            rows = [r for r in rows if r["level"] == lname]
            if rows:
                lv[key] = _held(rows)
    print("\nEach level's claims outside the reference set (check / test scenes):\n")
    print(table_head("level", "claimed F_peak error (%)", "check scenes passed",
                     "largest F_peak error there (%)", "largest x_peak error there (%)",
                     "fold outcome differs", "test scenes passed",
                     "largest F_peak error there (%)"))
    for lname, lv in levels_out.items():
        c, t = lv.get("checked"), lv.get("tested") or {}
        if c:
            print(f"| {lname} | {100 * lv['errors']['F_peak']:.1f} | {c['passed']} of "
                  f"{c['scenes']} | {100 * c['F_peak_max']:.1f} | {100 * c['x_peak_max']:.1f} | "
                  f"{c['fold_disagrees']} | "
                  + (f"{t['passed']} of {t['scenes']} | {100 * t['F_peak_max']:.1f} |" if t
                     else "– | – |"))
    # ensembles: the median over the mesh shifts ENSEMBLE_SHIFTS at one size, a level of
    # its own (``<level>_ensemble``), claimed on the reference set and checked on the check
    # and test scenes like a single run
    n = len(ENSEMBLE_SHIFTS)
    print(f"\nEnsembles: the median of the runs at mesh shifts {list(ENSEMBLE_SHIFTS)} of an "
          "element (claims on the reference set; check and test scenes as above):\n")
    print(table_head("level", "runs", "claimed F_peak error (%)", "claimed x_peak error (%)",
                     "fold outcome agrees", "reference scenes", "check scenes passed",
                     "largest F_peak error there (%)", "test scenes passed",
                     "largest F_peak error there (%)", "CPU / one finest run",
                     "wall on 2 cores / one finest run"))
    finest = min(levels_out.values(), key=lambda v: v["surface_element_m"])
    unit = _work(finest)
    ensembles = {}
    for lname, lv in levels_out.items():
        h = lv["surface_element_m"]
        if not any(abs(h - e) < 1e-12 for e in ENSEMBLE_H):
            continue
        errs, agrees, refs_seen = {"F_peak": [], "x_peak": []}, [], set()
        for name in refs:
            ens, ref = _ensemble(data.get(name, {}), h), _reference(data.get(name, {}))
            if ens is None or ref is None or ref[0] >= h:
                continue
            errs["F_peak"].append(abs(ens["F_peak_N"] / ref[1]["F_peak_N"] - 1))
            errs["x_peak"].append(abs(ens["x_peak_m"] / ref[1]["x_peak_m"] - 1))
            if (want := _ref_outcome(ref[1], h)) is not None:
                agrees.append(ens["fold_before_peak"] == want)
                refs_seen.add(want)
        if not errs["F_peak"]:
            continue
        claim = {"F_peak": max(errs["F_peak"]), "x_peak": max(errs["x_peak"]),
                 "fold_size_m": None}
        folds = bool(agrees) and all(agrees) and refs_seen == {True, False}
        ename = f"{lname}_ensemble"
        held = {}
        for key, names in (("checked", checks), ("tested", tests)):
            rows = []
            for name in names:
                ens, ref = _ensemble(data.get(name, {}), h), _reference(data.get(name, {}))
                if ens is None or ref is None or ref[0] > REF_H:
                    continue
                rows.append(_outside_row(name, ename, [ens], ref[1], h, claim, folds))
            if rows:
                held[key] = _held(rows)
                (check_rows if key == "checked" else test_rows).extend(rows)
        shifts = ", ".join(f"{x:g}" for x in ENSEMBLE_SHIFTS)
        guarantee = (f"the median of {n} runs at mesh shifts {shifts} "
                     f"of a {h * 1e6:g} µm element: F_peak within the errors stated, less "
                     "moved by where the nodes lie than one run")
        ensembles[ename] = {
            "surface_element_m": h, "rtol": lv["rtol"], "mesh_shifts": list(ENSEMBLE_SHIFTS),
            "classifies_folds": folds,
            "guarantee": guarantee + ("" if folds else "; does NOT classify folds (measured)"),
            "errors": claim, "spread": {"F_peak": None, "x_peak": None},
            # ``runs`` runs of the level's cost (wall time: one after another; on 2 cores
            # two run side by side)
            "cost": {**lv["cost"], "runs": n,
                     "wall_time_s": None if lv["cost"]["wall_time_s"] is None
                     else n * lv["cost"]["wall_time_s"]}, "evidence": "measured",
            "scenes": [nm for nm in refs if _ensemble(data.get(nm, {}), h) is not None],
            "fold_outcome_agreement": f"{sum(agrees)} of {len(agrees)}" if agrees else "–",
            **held}
        c, t = held.get("checked", {}), held.get("tested", {})
        print(f"| {ename} | {n} | {100 * claim['F_peak']:.1f} | {100 * claim['x_peak']:.1f} | "
              f"{ensembles[ename]['fold_outcome_agreement']} | {len(errs['F_peak'])} | "
              f"{_cell(c)} | {_cell(t)} | {n * _work(lv) / unit:.2f} | "
              f"{-(-n // 2) * _work(lv) / unit:.2f} |")
    levels_out.update(ensembles)
    # level = "auto": the library's rule (the cheapest level, ensembles included, whose
    # errors on the reference set and on the check scenes meet the tolerance), judged on
    # the test scenes, which neither the claims nor the choice saw
    from afmconfocal.simulate.levels import _level, choose_level

    table = {n: _level(n, v, "bench") for n, v in levels_out.items()}
    auto = []
    for tol in (0.05, 0.10, 0.15):
        entry = {"tolerance": {"F_peak": tol}}
        try:
            ch = choose_level({"F_peak": tol}, table=table)
            picked = levels_out[ch.level]
            entry.update(picked=ch.level, reason=ch.reason,
                         cpu_per_finest_run=_work(picked) / unit,
                         wall_per_finest_run_2_cores=_work(picked) / unit
                         / min(2, picked["cost"].get("runs", 1)),
                         scenes=_scene_errors(test_rows, ch.level, tol))
            print(f"\nlevel = \"auto\", tolerance F_peak {100 * tol:g} %: {ch.reason} "
                  f"(CPU {entry['cpu_per_finest_run']:.2f}, wall on 2 cores "
                  f"{entry['wall_per_finest_run_2_cores']:.2f} x one run at the finest level)")
        except ValueError as exc:
            entry.update(picked=None, reason=str(exc))
            print(f"\nlevel = \"auto\", tolerance F_peak {100 * tol:g} %: {exc}")
        for name, r in entry.get("scenes", {}).items():
            print(f"  test scene {name}: F_peak error {100 * r['F_peak_error']:.2f} % "
                  f"{'PASS' if r['pass'] else 'FAIL'}")
        auto.append(entry)
    if args.json:
        m = machine()
        doc = {"schema": "afmconfocal.levels/1",
               "measured": {
                   "date": m["date"], "machine": f"{m['host']}, {m['cpu']}, {m['cores']} "
                   "cores; the runs of 2026-12-21 14:59-16:06 UTC (session 11, numpy kernel) "
                   "shared by ~6 sessions, the 0.2 um runs and the 0.25 um runs at shift 0.25 "
                   "(19:26-19:45 UTC, session 12, compiled kernel) two at a time alone, the "
                   "session-13 runs (20:20-21:30 UTC: the new check scenes, the 0.2 um runs at "
                   "shift 0.5 of the scenes that joined the reference set, ref_fold at 0.25 um "
                   "shift 0.25; compiled kernel) two to four at a time beside another session; "
                   "the session-14 runs (22:57-23:35 UTC: shift 0.5 at 0.3 and 0.25 um of every "
                   "scene, the two test scenes at every size; compiled kernel) two to five at "
                   "a time: wall times are upper bounds and not comparable between them; DOFs "
                   "and Newton iterations do not depend on the load",
                   "command": "python benchmarks/bench_levels.py run --store DIR && "
                              "python benchmarks/bench_levels.py table --store DIR "
                              "--json afmconfocal/simulate/levels.json",
                   "reference": f"{', '.join(refs)}: R 8.5 µm on 80 × 30 µm, elastic "
                                f"1.89 kPa, reference {REF_H * 1e6:g} µm elements with "
                                f"mesh shifts {list(REF_SHIFTS)} of an element",
                   "note": "errors are the worst single run over mesh shifts against the "
                           "reference median (an ensemble level: the worst median of its "
                           "runs), measured with solver rtol 1e-4 (the paper scenes' "
                           "setting); the level's own rtol applies otherwise; check scenes "
                           "were outside the claims, test scenes outside the claims and the "
                           "choice of level = \"auto\""},
               "levels": levels_out, "reference_set": reference, "checks": check_rows,
               "tests": test_rows,
               "runs": {name: {f"{h:.3g}": {f"{sh:g}": _run_row(r) for sh, r in sorted(
                   v.items())} for h, v in sorted(hs.items())} for name, hs in data.items()},
               "auto_check": auto, "paper_box": PAPER_BOX}
        from afmconfocal.util.atomic import write_text

        write_text(args.json, json.dumps(doc, indent=1) + "\n")
        print(f"\nwrote {args.json}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--store", type=Path, required=True)
    r.add_argument("--part", type=int, default=0, help="run every PARTS-th from PART")
    r.add_argument("--parts", type=int, default=1)
    r.add_argument("--only", help="only the runs of this scene")
    r.add_argument("--h", type=float, help="only this element size (m)")
    r.add_argument("--shift", type=float, help="only this mesh shift (elements)")
    r.add_argument("--budget", type=float, default=0.0, help="stop starting runs after S s")
    t = sub.add_parser("table")
    t.add_argument("--store", type=Path, required=True)
    t.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    return cmd_run(args) if args.cmd == "run" else cmd_table(args)


if __name__ == "__main__":
    sys.exit(main())
