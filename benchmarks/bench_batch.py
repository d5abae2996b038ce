"""Benchmark: ``afmconfocal batch`` throughput (files per second).

Run::

    python benchmarks/bench_batch.py [--files 200] [--jobs 1 2]

Generates a lab folder of ``--files`` synthetic JPK files (friction-loop
calibrations, lateral tests over d/R × v × fold/no fold, and normal-adhesion
curves when :mod:`afmconfocal.synth.adhesion_files` is present), then times the
batch with and without the PNG per curve, for each ``--jobs`` value.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import machine_line

from afmconfocal.synth.lateral_files import _write, calibration_curve, lateral_curve
from afmconfocal.workflow.batch import run_batch


def make_lab(root: Path, n_files: int, seed: int = 0) -> dict[str, int]:
    rng = np.random.default_rng(seed)
    counts = {"calibration": 0, "lateral": 0, "adhesion": 0}
    try:
        from afmconfocal.synth import adhesion_files
    except ImportError:
        adhesion_files = None
    n_adh = n_files // 4 if adhesion_files is not None else 0
    n_cal = 2
    for i in range(n_cal):
        c, t = calibration_curve(rng)
        _write(root / f"cal_{i}.jpk-force", c, t)
        counts["calibration"] += 1
    ratios, speeds = (0.03, 0.1, 0.4, 0.9), (0.1e-6, 1e-6, 10e-6)
    for i in range(n_files - n_cal - n_adh):
        c, t = lateral_curve(rng, d_over_R=ratios[i % 4], v_m_per_s=speeds[(i // 4) % 3],
                             folding=bool(i % 2), stage_channel=bool(i % 3))
        _write(root / f"lateral_{i:03d}.jpk-force", c, t)
        counts["lateral"] += 1
    for i in range(n_adh):
        c, t = adhesion_files.adhesion_curve(rng, W=(5e-3, 10e-3, 20e-3, 40e-3)[i % 4],
                                             E_star=(50e3, 100e3, 200e3)[i % 3])
        _write(root / f"adhesion_{i:03d}.jpk-force", c, t)
        counts["adhesion"] += 1
    (root / "probe.json").write_text(json.dumps({"radius_m": 8.5e-6}))
    return counts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--files", type=int, default=200)
    ap.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)
    print(machine_line("bench_batch"))
    with tempfile.TemporaryDirectory() as tmp:
        lab = Path(tmp) / "lab"
        lab.mkdir()
        t0 = time.perf_counter()
        counts = make_lab(lab, args.files)
        size = sum(p.stat().st_size for p in lab.glob("*.jpk-force")) / 1e6
        print(f"# {args.files} files ({counts}), {size:.1f} MB, generated in "
              f"{time.perf_counter() - t0:.1f} s")
        print(f"{'jobs':>4} {'plots':>5} {'wall s':>8} {'files/s':>8} {'failed':>6}")
        for jobs in args.jobs:
            for plots in (False, True):
                out = Path(tmp) / f"out_{jobs}_{plots}"
                t0 = time.perf_counter()
                s = run_batch(lab, out, jobs=jobs, plots=plots, progress=False)
                wall = time.perf_counter() - t0
                print(f"{jobs:>4} {str(plots):>5} {wall:8.2f} {s.files / wall:8.1f} "
                      f"{len(s.failed):>6}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
