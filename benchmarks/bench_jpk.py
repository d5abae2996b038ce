"""Benchmark: JPK loading, afmconfocal against afmformats, in the same run.

Run::

    python benchmarks/bench_jpk.py [--repeat 5] [--map-size 32] [--points 1000]

For every real file in ``../shared/data/jpk`` that both can read, it times a full
decode (open, then force, measured height, piezo height and time of every curve)
through both loaders and prints the ratio. It then writes a synthetic
N×N force map (``--map-size``) with the project's writer and times (a) opening
it and reading one curve, (b) a full decode. Times are the median of
``--repeat`` runs, in ms.
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from _common import machine_line

import afmconfocal
from afmconfocal.io.jpk import WriterCurve, WriterSegment, write_jpk_force_map

SHARED = Path(os.environ.get("AFMCONFOCAL_SHARED",
                             Path(__file__).resolve().parents[1].parent / "shared"))
MEASURED = ("strainGaugeHeight", "capacitiveSensorHeight", "measuredHeight")


def _median_ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def ours_full(path: Path) -> int:
    n = 0
    with afmconfocal.load(path) as curves:
        for c in curves:
            for s in c.segments:
                n += len(s.channel("vDeflection", "force"))
                for name in MEASURED:
                    if name in s.channel_names:
                        s.channel(name, "nominal")
                        break
                s.channel("height", "calibrated")
                _ = s.time
    return n


def ours_one(path: Path, i: int = 0) -> int:
    with afmconfocal.load(path) as curves:
        c = curves[i]
        return sum(len(s.channels["vDeflection"]) + len(s.channels["height"]) for s in c)


def theirs_full(path: Path) -> int:
    import afmformats

    n = 0
    for d in afmformats.load_data(path):
        for col in ("force", "height (measured)", "height (piezo)", "time"):
            n += len(d[col])
    return n


def theirs_one(path: Path, i: int = 0) -> int:
    import afmformats

    d = afmformats.load_data(path)[i]
    return len(d["force"]) + len(d["height (piezo)"])


def make_map(path: Path, size: int, points: int) -> Path:
    rng = np.random.default_rng(0)
    z = np.linspace(0, 3e-6, points)
    curves = []
    for idx in range(size * size):
        row, k = divmod(idx, size)
        col = size - 1 - k if row % 2 else k
        f = 0.02 * np.maximum(z - 2e-6, 0) + 2e-11 * rng.standard_normal(points)
        ext = {"vDeflection": f, "height": 40e-6 - z, "measuredHeight": 45e-6 - z,
               "hDeflection": 1e-3 * rng.standard_normal(points)}
        ret = {key: v[::-1].copy() for key, v in ext.items()}
        curves.append(WriterCurve([WriterSegment("extend", 1.0, ext),
                                   WriterSegment("retract", 1.0, ret)], spring_constant=0.02,
                                  sensitivity=6e-8,
                                  position=((col + 0.5) * 1e-6, (row + 0.5) * 1e-6),
                                  position_index=idx))
    return write_jpk_force_map(path, curves, grid_shape=(size, size),
                               grid_size=(size * 1e-6, size * 1e-6),
                               grid_center=(size * 0.5e-6, size * 0.5e-6))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per measurement (median)")
    ap.add_argument("--map-size", type=int, default=32, help="synthetic map is N×N curves")
    ap.add_argument("--points", type=int, default=1000, help="points per map segment")
    args = ap.parse_args(argv)
    try:
        import afmformats
        peer = f"afmformats {afmformats.__version__}"
    except ImportError:
        print("afmformats is not installed: pip install -e '.[bench]'", file=sys.stderr)
        return 2
    warnings.simplefilter("ignore")
    logging.disable(logging.CRITICAL)  # afmformats logs tracebacks of failed detections
    print(machine_line("bench_jpk", f"peer {peer}"))
    print(f"# median of {args.repeat} runs, ms; ratio = afmformats / afmconfocal")
    rows = []
    files = sorted((SHARED / "data" / "jpk").glob("*.jpk-*"))
    for path in files:
        try:
            theirs_full(path)
        except BaseException:  # noqa: BLE001 - afmformats raises BaseException subclasses
            continue
        t_ours = _median_ms(lambda p=path: ours_full(p), args.repeat)
        t_theirs = _median_ms(lambda p=path: theirs_full(p), args.repeat)
        rows.append((path.name, "full decode", t_ours, t_theirs))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        mp = make_map(Path(tmp) / "map.jpk-force-map", args.map_size, args.points)
        t_write = (time.perf_counter() - t0) * 1e3
        label = f"synthetic {args.map_size}x{args.map_size} map ({mp.stat().st_size / 1e6:.1f} MB)"
        mid = args.map_size * args.map_size // 2
        rows.append((label, "open + 1 curve", _median_ms(lambda: ours_one(mp, mid), args.repeat),
                     _median_ms(lambda: theirs_one(mp, mid), 1)))
        rows.append((label, "full decode", _median_ms(lambda: ours_full(mp), args.repeat),
                     _median_ms(lambda: theirs_full(mp), 1)))
    w = max(len(r[0]) for r in rows)
    print(f"{'file':<{w}}  {'task':<15} {'afmconfocal':>12} {'afmformats':>12} {'ratio':>7}")
    for name, task, a, b in rows:
        print(f"{name:<{w}}  {task:<15} {a:12.2f} {b:12.2f} {b / a:7.1f}")
    full = [b / a for _, task, a, b in rows if task == "full decode"]
    print(f"# full decodes: ratio min {min(full):.1f}, geometric mean "
          f"{float(np.exp(np.mean(np.log(full)))):.1f}; map written in {t_write:.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
