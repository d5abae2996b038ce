"""Indentation fits of a whole force map: afmconfocal (one vectorised fit) against nanite.

A synthetic N × N force map (default 32 × 32, 1000 points per segment) of a Hertz
paraboloid (R = 10 µm, ν = 0.5) on a tilted surface with E varying 5–15 kPa over the grid,
0.5 % force noise, is written with the project's JPK writer. Both tools then load the
file and fit every approach with the same model, range (whole approach), contact-point
rule (free, started at the baseline-band point) and axis (tip position from the measured
force, raw force, free offset, no contact-point weighting). nanite fits curve by curve
(lmfit); afmconfocal fits all curves in one batched Levenberg–Marquardt.

Usage::

    python benchmarks/bench_indentation.py [--n 32] [--points 1000] [--nanite-curves 1024]

``--nanite-curves`` fits only the first curves with nanite (its time is then scaled to
the whole map and the row says so). Prints a markdown table and the agreement.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, table_head  # noqa: E402

import afmconfocal  # noqa: E402
from afmconfocal.indentation import (  # noqa: E402
    IndentationOptions,
    approach_arrays,
    band_contact_points,
    fit_approaches,
)
from afmconfocal.io.jpk.writer import WriterCurve, WriterSegment, write_jpk_force_map  # noqa: E402
from afmconfocal.synth.indentation_curves import approach_curve  # noqa: E402

R = 10e-6


def make_map(path: Path, n: int, points: int, seed: int = 0) -> np.ndarray:
    """Write the n × n map; returns the true E per curve (file order), Pa."""
    rng = np.random.default_rng(seed)
    k, s, pitch = 0.05, 6e-8, 1e-6
    curves, truth = [], []
    for idx in range(n * n):
        row, kk = divmod(idx, n)
        col = n - 1 - kk if row % 2 else kk
        E = 10e3 + 5e3 * np.sin(2 * np.pi * col / n) * np.cos(2 * np.pi * row / n)
        cp = 20e-6 + 0.03 * col * pitch - 0.02 * row * pitch
        c = approach_curve(rng, E=E, radius=R, spring_constant=k, contact_point=cp,
                           depth=1e-6, baseline_length=3e-6, points=points, noise_rel=0.005)
        hr = c.height_m[::-1].copy()
        ext = {"vDeflection": c.force_N, "height": c.height_m, "measuredHeight": c.height_m}
        ret = {"vDeflection": c.force_N[::-1].copy(), "height": hr, "measuredHeight": hr}
        span = float(c.height_m[0] - c.height_m[-1])
        wc = WriterCurve([WriterSegment("extend", 1.0, ext, z_start=span, z_end=0.0),
                          WriterSegment("retract", 1.0, ret, z_start=0.0, z_end=span)],
                         spring_constant=k, sensitivity=s)
        wc.position, wc.position_index = ((col + 0.5) * pitch, (row + 0.5) * pitch), idx
        curves.append(wc)
        truth.append(E)
    write_jpk_force_map(path, curves, grid_shape=(n, n), grid_size=(n * pitch, n * pitch),
                        grid_center=(n * pitch / 2, n * pitch / 2), back_and_forth=True)
    return np.array(truth)


def run_ours(path: Path, same_rule: bool):
    t0 = time.perf_counter()
    with afmconfocal.load(path) as curves:
        arrays = [approach_arrays(c) for c in curves]
    t_load = time.perf_counter() - t0
    hs, fs, ks = [a[0] for a in arrays], [a[1] for a in arrays], [a[2] for a in arrays]
    t1 = time.perf_counter()
    if same_rule:
        cp0 = band_contact_points(hs, fs, ks)  # the rule, for all curves at once
        opts = IndentationOptions(radius_m=R, tip="measured", baseline="none")
        fits = fit_approaches(hs, fs, ks, opts, initial_contact_points_m=cp0)
    else:
        fits = fit_approaches(hs, fs, ks, IndentationOptions(radius_m=R))
    t_fit = time.perf_counter() - t1
    return fits, t_load, t_fit


def run_nanite(path: Path, limit: int):
    import nanite

    t0 = time.perf_counter()
    group = nanite.load_group(path)
    t_load = time.perf_counter() - t0
    out = []
    t1 = time.perf_counter()
    for i in range(min(limit, len(group))):
        ap = group[i]
        ap.apply_preprocessing(["compute_tip_position"])
        seg = ap["segment"] == 0
        k = ap.metadata["spring constant"]
        cp0 = float(band_contact_points([np.asarray(ap["height (measured)"][seg])],
                                        [np.asarray(ap["force"][seg])], k)[0])
        params = nanite.model.model_hertz_paraboloidal.get_parameter_defaults()
        params["R"].set(R)
        params["baseline"].vary = True
        params["contact_point"].set(cp0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ap.fit_model(model_key="hertz_para", params_initial=params, range_x=(0, 0),
                         range_type="absolute", x_axis="tip position", y_axis="force",
                         segment="approach", weight_cp=False)
        pf = ap.fit_properties["params_fitted"]
        out.append((pf["E"].value, pf["contact_point"].value))
    t_fit = time.perf_counter() - t1
    return np.array(out), t_load, t_fit, len(group)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=32, help="map is n × n")
    p.add_argument("--points", type=int, default=1000, help="points per segment")
    p.add_argument("--repeat", type=int, default=3,
                   help="afmconfocal timings: median of this many runs (nanite runs once)")
    p.add_argument("--nanite-curves", type=int, default=None,
                   help="fit only this many curves with nanite (default: all)")
    a = p.parse_args(argv)
    total = a.n * a.n
    limit = a.nanite_curves or total
    print(machine_line("bench_indentation", f"{a.n}x{a.n} map, {a.points} points/segment, "
                       f"Hertz R = 10 um, 0.5 % noise; afmconfocal median of {a.repeat} runs"))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "map.jpk-force-map"
        truth = make_map(path, a.n, a.points)
        runs_same = [run_ours(path, same_rule=True) for _ in range(a.repeat)]
        runs_def = [run_ours(path, same_rule=False) for _ in range(a.repeat)]
        fits_same, fits_def = runs_same[0][0], runs_def[0][0]
        l1, f1 = (float(np.median([r[i] for r in runs_same])) for i in (1, 2))
        l2, f2 = (float(np.median([r[i] for r in runs_def])) for i in (1, 2))
        try:
            nan, l3, f3, n_loaded = run_nanite(path, limit)
        except ImportError:
            nan = None
    E_same = np.array([r.E_Pa for r in fits_same])
    cp_same = np.array([r.contact_point_m for r in fits_same])
    E_def = np.array([r.E_Pa for r in fits_def])
    print(table_head("tool", "settings", "curves fitted", "load (s)", "fit (s)",
                     "load + fit, whole map (s)", "fit per curve (ms)", "speed-up (fit)",
                     "speed-up (load + fit)"))
    rows = [("afmconfocal", "nanite's rule", total, l1, f1),
            ("afmconfocal", "defaults (tilt, model tip)", total, l2, f2)]
    if nan is not None:
        rows.append(("nanite 4.2.3", "hertz_para, same rule", len(nan), l3, f3))
    nan_fit_map = f3 * total / len(nan) if nan is not None else None
    for tool, settings, n, tl, tf in rows:
        fit_map = tf * total / n
        su = f"{nan_fit_map / fit_map:.0f}×" if nan_fit_map else ""
        su2 = f"{(l3 + nan_fit_map) / (tl + fit_map):.0f}×" if nan_fit_map else ""
        scaled = " (scaled)" if n < total else ""
        print(f"| {tool} | {settings} | {n} | {tl:.2f} | {tf:.2f} | "
              f"{tl + fit_map:.2f}{scaled} | {1e3 * tf / n:.2f} | {su} | {su2} |")
    e1, e2 = np.abs(E_same / truth - 1), np.abs(E_def / truth - 1)
    print(f"# E against the truth (nanite's rule): median |dE/E| {np.median(e1):.2%}, "
          f"max {np.max(e1):.2%}; defaults: median {np.median(e2):.2%}, max {np.max(e2):.2%}")
    if nan is not None:
        m = len(nan)
        dE = E_same[:m] / nan[:, 0] - 1
        dcp = cp_same[:m] - nan[:, 1]
        print(f"# afmconfocal against nanite ({m} curves): |dE/E| median "
              f"{np.median(np.abs(dE)):.3%}, max {np.max(np.abs(dE)):.3%}; "
              f"|d contact point| median "
              f"{np.median(np.abs(dcp)) * 1e9:.2f} nm, max {np.max(np.abs(dcp)) * 1e9:.2f} nm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
