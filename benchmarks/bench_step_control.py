"""Increment control: sized from the Newton count only, or from the items' error too (issue 23).

``[solver] step_control = "iterations"`` (the default) grows an increment after an easy one
and cuts a failed one by ``cutback``; ``"error"`` also sizes it from the implex cohesive
law's damage lag (:meth:`fem.solve.solver.Model.step_error`), so that increments follow
the damage front instead of being rejected at it. Both run the same scene, one after
the other, as ``python -m fem run`` (one process each, ``OMP_NUM_THREADS=1``)::

    python benchmarks/bench_step_control.py [--scene SCENE] [--h 0.4] [--rounds 1]
        [--stop peak] [--variants iterations error]

Prints per run: wall time (and to the peak), increments, Newton iterations, cut-backs by
reason, F_peak, x_peak, fold before the peak and its size at the peak; and the ratio of
wall times and of Newton iterations against ``iterations`` of the same round.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import machine_line, table_head

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fem.problem.scene import load_scene  # noqa: E402

SCENE = ROOT / "fem" / "scenes" / "paper_fig5_sigma5p5.toml"


def scene_text(scene_path: Path, h: float, stop: str, control: str) -> str:
    """The scene file at surface element ``h`` (µm), stopping at ``stop``, with
    ``[solver] step_control = control``."""
    text = re.sub(r"(?m)^surface_element\s*=.*$", f"surface_element = {h * 1e-6!r}",
                  scene_path.read_text())
    text = re.sub(r"(?m)^stop\s*=.*\n", "", text).replace("[loading]\n",
                                                          f'[loading]\nstop = "{stop}"\n', 1)
    text = re.sub(r"(?m)^step_control\s*=.*\n", "", text)
    return text.replace("[solver]\n", f'[solver]\nstep_control = "{control}"\n', 1)


def run_one(toml: Path, out: Path) -> dict:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "fem", "run", str(toml), "--out", str(out),
                    "--quiet"], check=False, env=env, cwd=ROOT)
    wall = time.perf_counter() - t0
    s = json.loads((out / "summary.json").read_text())
    return {"wall": wall, **s}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scene", type=Path, default=SCENE)
    p.add_argument("--h", type=float, default=0.4, help="surface element (µm)")
    p.add_argument("--stop", default="peak", help="[loading] stop (peak, release, ...)")
    p.add_argument("--rounds", type=int, default=1)
    p.add_argument("--variants", nargs="+", default=["iterations", "error"],
                   choices=["iterations", "error"])
    a = p.parse_args(argv)
    print(machine_line("bench_step_control", f"{a.scene.name} at {a.h:g} µm, stop {a.stop}"))
    print(table_head("round", "step_control", "wall time (s)", "to the peak (s)",
                     "increments", "Newton iterations", "cut-backs (reasons)", "F_peak (nN)",
                     "x_peak (µm)", "fold before peak", "fold at peak (µm)", "stop",
                     "wall / first", "iterations / first"))
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(a.rounds):
            order = a.variants if k % 2 == 0 else a.variants[::-1]
            res = {}
            for v in order:
                toml = Path(tmp) / f"{v}.toml"
                toml.write_text(scene_text(a.scene, a.h, a.stop, v))
                load_scene(toml)  # validated before anything runs
                res[v] = run_one(toml, Path(tmp) / f"{v}{k}")
            first = res[a.variants[0]]
            for v in a.variants:
                r = res[v]
                reasons = ", ".join(f"{n} {m}" for m, n in sorted(
                    r.get("cutback_reasons", {}).items(), key=lambda kv: -kv[1]))
                fsize = r.get("fold_size_at_peak_m")
                print(f"| {k + 1} | {v} | {r['wall']:.1f} | "
                      f"{r.get('wall_time_to_peak_s') or float('nan'):.1f} | "
                      f"{r['increments']} | {r['newton_iterations']} | {r['cutbacks']} "
                      f"({reasons}) | {(r.get('F_peak_N') or 0) * 1e9:.2f} | "
                      f"{(r.get('x_peak_m') or 0) * 1e6:.2f} | {r.get('fold_before_peak')} | "
                      f"{'–' if not fsize else format(fsize * 1e6, '.2f')} | "
                      f"{r['message']} | {r['wall'] / first['wall']:.2f} | "
                      f"{r['newton_iterations'] / first['newton_iterations']:.2f} |",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
