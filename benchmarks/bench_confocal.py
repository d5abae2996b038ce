"""Benchmark: confocal x-z frame analysis, accuracy against synthetic truth and speed.

Usage::

    python benchmarks/bench_confocal.py [--frames 80] [--snr 4 8 16] [--speed-frames 100]

Accuracy: independent random synthetic frames (:func:`afmconfocal.synth.confocal_stacks.
random_states`: d = 1-3.5 µm, R = 8.5 µm, trailing contact up to 12 % wider, half of the
frames with a fold 0.5-4 µm long, 0.5 µm wide, 90 % contrast, closing to a cusp over its
last 0.25 µm, 20-40° from vertical;
256 × 128 px of 0.2 µm, nominal z step 0.2 µm, axial scale 1.642, PSF σ 0.13 / 0.33 µm)
at each SNR, analysed with the known radius in the fast and the precise mode. Errors
are |measured − true|: median, 95th percentile and maximum. Fold recall counts folds
≥ 1 µm; false positives are detections in frames without a fold.

Stacks (``--stack-frames N``; ``--stack-seeds 5 15 25`` pools three sets of three): drag
stacks from :func:`afmconfocal.synth.confocal_stacks.drag_states` stretched to N frames
(rest, then the sphere drifts at constant velocity, the trailing contact widens, a fold
forms at the leading edge and passes under the probe), at d = 1.2, 2.2 and 3.4 µm,
analysed with :func:`afmconfocal.confocal.pipeline.analyse_record` per frame
(``track="none"``), with the stack-level track of the sphere (``"smooth"``), and with the
fold size tracked too (``apply_track(..., track_folds=True)``, kink penalty 1.5);
ms/frame is the per-frame analysis.

Speed: frames per second of ``analyse_frame`` on 512 × 256 frames (0.1 µm pixels),
one process, OpenCV limited to one thread.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _common import machine_line  # noqa: E402

from afmconfocal.confocal.frames import analyse_frame  # noqa: E402
from afmconfocal.confocal.pipeline import analyse_record, apply_track  # noqa: E402
from afmconfocal.io.stack import Stack  # noqa: E402
from afmconfocal.synth.confocal_render import Scene, render_frame  # noqa: E402
from afmconfocal.synth.confocal_stacks import (  # noqa: E402
    drag_states,
    make_stack,
    random_states,
)

R = 8.5e-6


def evaluate(snr: float, mode: str, n: int, seed: int = 1) -> dict:
    scene = replace(Scene(), snr=snr)
    states = random_states(n, seed)
    rng = np.random.default_rng(seed + 1000)
    rows = []
    t_an = 0.0
    for i, st in enumerate(states):
        img, tr = render_frame(scene, st, rng, 0)
        t0 = time.perf_counter()
        r = analyse_frame(img, i, dx_m=scene.dx_m, dz_m=scene.dz_m,
                          axial_scale=scene.axial_scale, radius_m=R, mode=mode)
        t_an += time.perf_counter() - t0
        L = tr["fold"]["length_m"] if tr["fold"] else 0.0
        rows.append((r.center_x_m - tr["center_x_m"], r.center_z_m - tr["center_z_m"],
                     r.depth_m - tr["depth_m"], L, r.fold.detected,
                     r.fold.length_m - L if r.fold.detected else np.nan))
    a = np.array(rows, float)
    cx, cz, dd, L, det, dl = (a[:, k] for k in range(6))
    big = L >= 1e-6
    none = L == 0
    stats = lambda v: (np.nanmedian(np.abs(v)), np.nanpercentile(np.abs(v), 95),  # noqa: E731
                       np.nanmax(np.abs(v)))
    return {"snr": snr, "mode": mode, "n": n, "cx": stats(cx), "cz": stats(cz), "d": stats(dd),
            "recall": det[big].mean() if big.any() else np.nan,
            "fp": det[none].mean() if none.any() else np.nan,
            "n_big": int(big.sum()), "n_none": int(none.sum()),
            "dl": stats(dl[big & (det > 0)]) if (big & (det > 0)).any() else (np.nan,) * 3,
            "dl_ok": float(np.mean(np.abs(dl[big & (det > 0)]) <= 0.3e-6))
            if (big & (det > 0)).any() else np.nan,
            "ms": 1e3 * t_an / n}


STACK_DEPTHS_M = (1.2e-6, 2.2e-6, 3.4e-6)


def evaluate_stacks(snr: float, mode: str, n_frames: int, seed: int = 5,
                    seeds: tuple[int, ...] | None = None) -> dict:
    """Centre, depth and fold errors on drag stacks: per frame, tracked, tracked + folds.

    ``seeds``: one set of three stacks (d = 1.2, 2.2, 3.4 µm, seeds s, s+1, s+2) per
    entry, pooled (default: ``(seed,)``).
    """
    scene = replace(Scene(), snr=snr)
    variants = {"none": None, "smooth": {}, "smooth+folds": {"track_folds": True}}
    err: dict[str, list[np.ndarray]] = {k: [] for k in variants}
    fold_err: dict[str, list[np.ndarray]] = {k: [] for k in variants}
    rec: dict[str, list[tuple]] = {k: [] for k in variants}
    off = 0
    t_an = 0.0
    runs = [(s0 + k, d) for s0 in (seeds or (seed,)) for k, d in enumerate(STACK_DEPTHS_M)]
    for sd, d in runs:
        frames, truth = make_stack(scene, drag_states(n_frames, depth_m=d), sd)
        st = Stack(frames, scene.dx_m, scene.dz_m, np.arange(n_frames) * 0.5)
        true = np.array([[t["center_x_m"], t["center_z_m"], t["depth_m"]] for t in truth])
        L = np.array([t["fold"]["length_m"] if t["fold"] else 0.0 for t in truth])
        big = L >= 1e-6
        t0 = time.perf_counter()
        base = analyse_record(st, radius=R, axial_scale=scene.axial_scale, mode=mode,
                              track="none", lead_sign=1).table
        t_an += time.perf_counter() - t0
        for name, kw in variants.items():
            tab = base if kw is None else apply_track(base, R, **kw)
            meas = tab[["center_x_m", "center_z_m", "depth_m"]].to_numpy(float)
            err[name].append(meas - true)
            det = tab["fold_detected"].to_numpy(bool)
            fold_err[name].append(np.where(big & det, tab["fold_size_m"].to_numpy(float)
                                           - L, np.nan))
            rec[name].append((det[big].sum(), big.sum(), det[L == 0].sum(), (L == 0).sum()))
            if name == "smooth":
                off += int(tab["flags"].str.contains("off_track").sum())
    stats = lambda v: (np.nanmedian(np.abs(v)), np.nanpercentile(np.abs(v), 95),  # noqa: E731
                       np.nanmax(np.abs(v)))
    out = {"snr": snr, "mode": mode, "n": n_frames * len(runs), "off_track": off,
           "ms": 1e3 * t_an / (n_frames * len(runs))}
    for name, e in err.items():
        a = np.concatenate(e)
        fe = np.concatenate(fold_err[name])
        r = np.array(rec[name]).sum(axis=0)
        out[name] = {"cx": stats(a[:, 0]), "cz": stats(a[:, 1]), "d": stats(a[:, 2]),
                     "dl": stats(fe), "dl_ok": float(np.mean(np.abs(fe[np.isfinite(fe)])
                                                            <= 0.3e-6)),
                     "recall": r[0] / max(r[1], 1), "fp": r[2] / max(r[3], 1),
                     "n_big": int(r[1]), "n_none": int(r[3])}
    return out


def speed(n: int, mode: str) -> float:
    import cv2

    cv2.setNumThreads(1)
    scene = replace(Scene(), nx=512, nz=256, dx_m=0.1e-6, dz_m=0.1e-6)
    states = random_states(8, 3)
    rng = np.random.default_rng(3)
    imgs = [render_frame(scene, st, rng, 0)[0] for st in states]
    analyse_frame(imgs[0], 0, dx_m=scene.dx_m, dz_m=scene.dz_m, axial_scale=scene.axial_scale,
                  radius_m=R, mode=mode)
    t0 = time.perf_counter()
    for i in range(n):
        analyse_frame(imgs[i % len(imgs)], i, dx_m=scene.dx_m, dz_m=scene.dz_m,
                      axial_scale=scene.axial_scale, radius_m=R, mode=mode)
    return n / (time.perf_counter() - t0)


def um(v: float) -> str:
    return "n/a" if not np.isfinite(v) else f"{v * 1e6:.3f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=80)
    ap.add_argument("--snr", type=float, nargs="+", default=[4.0, 8.0, 16.0])
    ap.add_argument("--modes", nargs="+", default=["fast", "precise"])
    ap.add_argument("--speed-frames", type=int, default=100)
    ap.add_argument("--stack-frames", type=int, default=0,
                    help="frames per drag stack for the tracking table (0: skip)")
    ap.add_argument("--stack-seeds", type=int, nargs="+", default=[5],
                    help="first seed of each set of three drag stacks (pooled)")
    ap.add_argument("--skip-frames", action="store_true",
                    help="skip the independent-frame accuracy table")
    args = ap.parse_args()
    print(machine_line("bench_confocal"))
    f3 = lambda s: " / ".join(um(v) for v in s)  # noqa: E731
    if args.stack_frames:
        print(f"\n| SNR | mode | track | centre x err (µm) med / p95 / max | centre z err | "
              f"depth err | fold recall (≥1 µm) | false pos. | fold size err med / p95 / max | "
              f"size within 0.3 µm | off_track frames | ms/frame |  "
              f"({len(STACK_DEPTHS_M) * len(args.stack_seeds)} stacks × {args.stack_frames} "
              f"frames, seeds {args.stack_seeds})")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for snr in args.snr:
            for mode in args.modes:
                e = evaluate_stacks(snr, mode, args.stack_frames, seeds=tuple(args.stack_seeds))
                for track in ("none", "smooth", "smooth+folds"):
                    g = e[track]
                    extra = f"{e['off_track']} of {e['n']}" if track == "smooth" else ""
                    print(f"| {snr:g} | {mode} | {track} | {f3(g['cx'])} | {f3(g['cz'])} | "
                          f"{f3(g['d'])} | {g['recall']:.0%} of {g['n_big']} | "
                          f"{g['fp']:.0%} of {g['n_none']} | {f3(g['dl'])} | {g['dl_ok']:.0%} | "
                          f"{extra} | {e['ms']:.1f} |", flush=True)
    if not args.skip_frames:
        print("\n| SNR | mode | centre x err (µm) med / p95 / max | centre z err | depth err | "
              "fold recall (≥1 µm) | false pos. | fold size err (µm) med / p95 / max | "
              "size within 0.3 µm | ms/frame |")
        print("|---|---|---|---|---|---|---|---|---|---|")
    for snr in args.snr if not args.skip_frames else ():
        for mode in args.modes:
            e = evaluate(snr, mode, args.frames)
            print(f"| {snr:g} | {mode} | {f3(e['cx'])} | {f3(e['cz'])} | {f3(e['d'])} | "
                  f"{e['recall']:.0%} of {e['n_big']} | {e['fp']:.0%} of {e['n_none']} | "
                  f"{f3(e['dl'])} | {e['dl_ok']:.0%} | {e['ms']:.1f} |", flush=True)
    if args.speed_frames:
        print("\n| mode | frames/s, 512 × 256, one core |\n|---|---|")
        for mode in args.modes:
            print(f"| {mode} | {speed(args.speed_frames, mode):.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
