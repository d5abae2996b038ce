"""Benchmark: the README main job run again with nothing new (every scene in the store).

Run::

    python benchmarks/bench_pipeline_rerun.py [--baseline CHECKOUT] [--repeat 5]

Each checkout (this one, and ``--baseline``, e.g. a ``git worktree`` of an earlier commit) runs
``python -m afmconfocal run pipelines/sample.toml`` once into its own output folder (simulating
the scenes), then ``--repeat`` more times in turn with the other; the table gives each rerun's
wall time (the whole process: start-up, imports, batch, Prony fit, report) and the ratio per
pair. Run it alone on the machine.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import machine_line, table_head

ROOT = Path(__file__).resolve().parents[1]


def _run(checkout: Path, out: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(checkout))
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "afmconfocal", "run",
                    str(checkout / "pipelines" / "sample.toml"), "--out", str(out), "--quiet"],
                   cwd=checkout, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, help="another checkout to compare with")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    checkouts = {"this": ROOT} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    with tempfile.TemporaryDirectory() as tmp:
        outs = {k: Path(tmp) / k for k in checkouts}
        first = {k: _run(c, outs[k]) for k, c in checkouts.items()}
        times: dict[str, list[float]] = {k: [] for k in checkouts}
        for _ in range(args.repeat):
            for k, c in checkouts.items():
                times[k].append(_run(c, outs[k]))
    print(machine_line("bench_pipeline_rerun", f"repeat {args.repeat}"))
    print(table_head("checkout", "first run (s)", "rerun min (s)", "rerun median (s)",
                     "rerun max (s)"))
    for k in checkouts:
        t = times[k]
        print(f"| {k} | {first[k]:.1f} | {min(t):.2f} | {statistics.median(t):.2f} | "
              f"{max(t):.2f} |")
    if args.baseline:
        ratios = [b / a for a, b in zip(times["this"], times["baseline"], strict=True)]
        print(f"\nbaseline / this, pair by pair: median {statistics.median(ratios):.2f}× "
              f"(min {min(ratios):.2f}, max {max(ratios):.2f})")


if __name__ == "__main__":
    main()
