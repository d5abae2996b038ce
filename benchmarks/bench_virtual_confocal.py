"""What the confocal estimator achieves on stacks rendered from fem results (the virtual lab).

    python benchmarks/bench_virtual_confocal.py RESULT_DIR [RESULT_DIR ...] [--snr 4 8 16]
        [--seeds 2] [--mode fast] [--depth-from reference|fit] [--skin stated|none]

Each result is rendered (``afmconfocal.virtual.confocal``) at each SNR and noise seed and
analysed by :func:`afmconfocal.confocal.analyse_record` with only the probe radius given and,
by default (``--depth-from reference``), two pre-contact reference frames of the same
field of view (:func:`afmconfocal.virtual.confocal.render_reference`, the surface imaged
before the probe touches it; ``--depth-from fit``: each frame's own far-field fit) and,
by default (``--skin stated``), the sample's stated unlabelled skin thickness (the
microscope's ``skin_thickness_m``, a property of the sample like the probe radius: the
fold sizes use the end of a closed slit's two-skin band; ``--skin none``: the cusp model).
Per SNR: fold recall (frames where fem has a counted fold of ≥ 1 µm, found by the
estimator), false positives (frames without self-contact in fem, where the estimator reports
a fold), the fold-size error on recalled frames (median |error| and share within 0.3 µm),
and the depth error against fem's depth (below the undeformed surface) and against the
depth below the frame-edge surface. Nothing is tuned: the renderer's settings are the
defaults of :class:`afmconfocal.virtual.Microscope`.

Fold truth for the confocal criteria (first table, "what a confocal sees"): fem's
geometric crease (``crease_size_m`` of the renderer's truth: the deformed surface's
faces closed to below 0.1 µm, half the skin, with or without fem's self-contact pairs,
all slits of a frame together): a fold frame has a crease ≥ 1 µm, a fold-free frame
neither self-contact nor a crease ≥ 0.3 µm, and the size is compared with the crease.
fem's self-contact fold size (``fold_size_m``) is tabulated beside it: recall of fem's
folds ≥ 1 µm, false positives among frames without self-contact, size against fem's.
Faces 0.01-0.05 µm apart image like faces in contact (two skins of 0.2 µm and a PSF of
0.13 / 0.67 µm), so only the crease is a truth the image can be held to.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
import pandas as pd
from _common import machine_line

from afmconfocal.confocal import analyse_record
from afmconfocal.io.stack import Stack
from afmconfocal.virtual import MICROSCOPE, load_result
from afmconfocal.virtual.confocal import render_reference, render_stack


def measure(result, snr: float, seed: int, mode: str, depth_from: str = "reference",
            track: str | None = None, skin: str = "stated") -> pd.DataFrame:
    m = replace(MICROSCOPE, snr=snr)
    rng = np.random.default_rng(seed)
    frames, truth, dt = render_stack(result, rng, m)
    ref = render_reference(result, rng, m)[0] if depth_from == "reference" else None
    st = Stack(frames=frames, pixel_size_x_m=m.dx_m, pixel_size_z_m=m.dz_m,
               frame_times_s=np.arange(len(frames)) * dt)
    est = analyse_record(st, radius=result.radius_m, mode=mode, reference=ref, track=track,
                         skin_thickness_m=m.skin_thickness_m if skin == "stated" else None
                         ).table
    tr = pd.DataFrame(truth)
    return pd.DataFrame({
        "result": result.name, "snr": snr, "seed": seed, "frame": tr["frame"],
        "true_fold": tr["fold_detected"] & (tr["fold_size_m"] >= 1e-6),
        "counted_fold": tr["fold_detected"],
        "self_contact": tr["self_contact"], "true_size_m": tr["fold_size_m"],
        "crease_m": tr["crease_size_m"],
        "found": est["fold_detected"].to_numpy(bool),
        "kind": est["fold_kind"].to_numpy(str) if "fold_kind" in est else "",
        "size_m": est["fold_size_m"].to_numpy(float),
        "depth_err_m": est["depth_m"].to_numpy(float) - tr["depth_m"],
        "depth_edges_err_m": est["depth_m"].to_numpy(float) - tr["depth_edges_m"],
        "center_err_m": est["center_x_m"].to_numpy(float) - tr["center_x_m"],
        # the sphere's bottom against the dye boundary under it (one skin below the sphere)
        "bottom_err_m": est["center_z_m"].to_numpy(float) - tr["center_z_m"] - m.skin_thickness_m,
        # the far-field level against the frame-edge surface (one skin below it)
        "far_field_err_m": est["far_field_z_m"].to_numpy(float) - tr["edge_surface_z_m"]
        - m.skin_thickness_m,
    })


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", nargs="+")
    ap.add_argument("--snr", type=float, nargs="+", default=[4.0, 8.0, 16.0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--mode", default="fast", choices=("fast", "precise"))
    ap.add_argument("--seed0", type=int, default=0, help="first noise seed")
    ap.add_argument("--depth-from", default="reference", choices=("reference", "fit"))
    ap.add_argument("--track", choices=("none", "smooth"),
                    help="stack-level sphere track (default: the mode's)")
    ap.add_argument("--skin", default="stated", choices=("stated", "none"),
                    help="give the analysis the sample's skin thickness (default) or not")
    ap.add_argument("--csv", help="also write the per-frame rows here")
    ap.add_argument("--from-csv", action="store_true",
                    help="RESULTS are per-frame CSVs of earlier runs: only print the tables")
    a = ap.parse_args()
    if a.from_csv:
        rows = pd.concat([pd.read_csv(p) for p in a.results], ignore_index=True)
        report(rows, float("nan"))
        return
    print(machine_line("bench_virtual_confocal", f"mode {a.mode}", f"seeds {a.seeds}",
                       f"depth from {a.depth_from}", f"track {a.track or 'default'}",
                       f"skin {a.skin}"))
    results = [load_result(p) for p in a.results]
    t0 = time.perf_counter()
    rows = pd.concat([measure(r, snr, seed, a.mode, a.depth_from, a.track, a.skin)
                      for r in results
                      for snr in a.snr for seed in range(a.seed0, a.seed0 + a.seeds)],
                     ignore_index=True)
    if a.csv:
        rows.to_csv(a.csv, index=False)
    report(rows, time.perf_counter() - t0)


def summary(rows: pd.DataFrame) -> None:
    """The acceptance table: per SNR, against the crease and against fem's self-contact."""
    print("\n| SNR | recall, crease ≥ 1 µm | FP, no self-contact and crease < 0.3 µm | "
          "size within 0.3 µm of the crease (of crease frames) | size error vs crease, "
          "median of found (µm) | recall, fem fold ≥ 1 µm | FP, no self-contact | "
          "size within 0.3 µm of fem's (of fem fold frames) | depth error median / p90 (µm) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for snr, g in rows.groupby("snr"):
        vis = g[g.crease_m >= 1e-6]
        free_c = g[~g.self_contact & (g.crease_m < 0.3e-6)]
        tf, free = g[g.true_fold], g[~g.self_contact]
        e_c = np.abs(vis.size_m - vis.crease_m)
        e_f = np.abs(tf.size_m - tf.true_size_m)
        d = np.abs(g.depth_err_m.dropna()) * 1e6

        def pc(x: pd.Series, n: int) -> str:
            return f"{x.mean():.0%} of {n}" if n else "–"
        print(f"| {snr:g} | {pc(vis.found, len(vis))} | {pc(free_c.found, len(free_c))} | "
              f"{pc(e_c <= 0.3e-6, len(vis))} | "
              f"{np.median(e_c[vis.found]) * 1e6 if vis.found.any() else np.nan:.2f} | "
              f"{pc(tf.found, len(tf))} | {pc(free.found, len(free))} | "
              f"{pc(e_f <= 0.3e-6, len(tf))} | "
              f"{np.median(d):.3f} / {np.percentile(d, 90):.3f} |")


def report(rows: pd.DataFrame, wall: float) -> None:
    """Print the tables of the module docstring from the per-frame rows."""
    summary(rows)
    print("\n| result | frames | frames with fold ≥ 1 µm | fem fold size range (µm) |")
    print("|---|---|---|---|")
    for name, g in rows[rows.snr == rows.snr.iloc[0]].groupby("result", sort=False):
        g0 = g[g.seed == g.seed.iloc[0]]
        sizes = g0.true_size_m[g0.true_fold] * 1e6
        span = f"{sizes.min():.2f}–{sizes.max():.2f}" if len(sizes) else "–"
        print(f"| {name} | {len(g0)} | {int(g0.true_fold.sum())} | {span} |")
    print("\n| SNR | fold recall (≥ 1 µm) | false positives (no self-contact) | "
          "size error median (µm) | sizes within 0.3 µm (of found; of all fold frames) | "
          "depth error vs fem median / p90 (µm) | depth within 0.05 µm "
          "| depth error vs frame edges median / p90 (µm) |")
    print("|---|---|---|---|---|---|---|---|")
    for snr, g in rows.groupby("snr"):
        tf, free = g[g.true_fold], g[~g.self_contact]
        rec = tf.found.mean() if len(tf) else np.nan
        fp = free.found.mean() if len(free) else np.nan
        hit = tf[tf.found]
        err = np.abs(hit.size_m - hit.true_size_m) * 1e6
        within = np.abs(tf.size_m - tf.true_size_m) <= 0.3e-6   # over all fold frames
        d1 = np.abs(g.depth_err_m.dropna()) * 1e6
        d2 = np.abs(g.depth_edges_err_m.dropna()) * 1e6
        print(f"| {snr:g} | {rec:.0%} of {len(tf)} | {fp:.0%} of {len(free)} | "
              f"{np.median(err) if len(err) else np.nan:.2f} | "
              f"{(err <= 0.3).mean() if len(err) else np.nan:.0%} "
              f"({within.mean() if len(tf) else np.nan:.0%} of all) | "
              f"{np.median(d1):.3f} / {np.percentile(d1, 90):.3f} | {(d1 <= 0.05).mean():.0%} | "
              f"{np.median(d2):.3f} / {np.percentile(d2, 90):.3f} |")
    print("\n| result | SNR | depth error vs fem median (µm) | vs frame edges median (µm) | "
          "centre x error median (µm) | sphere bottom error median (µm) | far-field level "
          "error median (µm, + = deeper) | fold recall | false positives |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (name, snr), g in rows.groupby(["result", "snr"], sort=False):
        tf, free = g[g.true_fold], g[~g.self_contact]
        rec = f"{tf.found.mean():.0%} of {len(tf)}" if len(tf) else "–"
        fp = f"{free.found.mean():.0%} of {len(free)}" if len(free) else "–"
        print(f"| {name} | {snr:g} | {np.nanmedian(g.depth_err_m) * 1e6:+.3f} | "
              f"{np.nanmedian(g.depth_edges_err_m) * 1e6:+.3f} | "
              f"{np.nanmedian(np.abs(g.center_err_m)) * 1e6:.3f} | "
              f"{np.nanmedian(g.bottom_err_m) * 1e6:+.3f} | "
              f"{np.nanmedian(g.far_field_err_m) * 1e6:+.3f} | {rec} | {fp} |")
    print("\nFalse positives split by fem's geometry (frames without self-contact; closed "
          "crease: faces within 0.1 µm over the stated length, `crease_size`):\n")
    print("| SNR | crease < 0.3 µm: FP | crease 0.3–1 µm: reported | crease ≥ 1 µm: reported "
          "| crease ≥ 1 µm: size error median (µm) |")
    print("|---|---|---|---|---|")
    for snr, g in rows.groupby("snr"):
        free = g[~g.self_contact]
        cells = []
        for lo, hi in ((0, 0.3e-6), (0.3e-6, 1e-6), (1e-6, np.inf)):
            sub = free[(free.crease_m >= lo) & (free.crease_m < hi)]
            cells.append(f"{sub.found.mean():.0%} of {len(sub)}" if len(sub) else "–")
        big = free[(free.crease_m >= 1e-6) & free.found]
        e = np.median(np.abs(big.size_m - big.crease_m)) * 1e6 if len(big) else np.nan
        print(f"| {snr:g} | {' | '.join(cells)} | {e:.2f} |")
    print("\nAgainst fem's surface geometry instead of its self-contact pairs (closed crease "
          "`crease_size`, faces within 0.1 µm):\n")
    print("| SNR | recall (crease ≥ 1 µm) | false positives (no self-contact, crease < 0.3 µm) "
          "| size error vs crease median (µm) | sizes within 0.3 µm of the crease |")
    print("|---|---|---|---|---|")
    for snr, g in rows.groupby("snr"):
        big = g[g.crease_m >= 1e-6]
        free = g[~g.self_contact & (g.crease_m < 0.3e-6)]
        e = np.abs(big.size_m - big.crease_m)[big.found] * 1e6
        print(f"| {snr:g} | {big.found.mean():.0%} of {len(big)} | "
              f"{free.found.mean():.0%} of {len(free)} | "
              f"{np.median(e) if len(e) else np.nan:.2f} | "
              f"{(e <= 0.3).mean() if len(e) else np.nan:.0%} |")
    if np.isfinite(wall):
        print(f"\n{len(rows)} frames rendered and analysed in {wall:.0f} s (shared machine)")


if __name__ == "__main__":
    main()
