"""Benchmark of the compiled substrate kernel (numba) against the numpy kernel, in the same run.

Usage::

    python benchmarks/bench_continuum_kernel.py [--part kernel scene] [--h 0.4 0.25 0.2]
        [--repeat 9] [--scene SCENE] [--scene-h 0.4] [--rounds 1]

Parts (each prints a markdown table):

* ``kernel``: the substrate item's tangent + residual evaluation and its residual alone
  (``NearlyIncompressibleSolid.evaluate``, median of ``--repeat``, single-threaded BLAS) on
  ``fem/scenes/paper_fig5_sigma5p5.toml`` at each surface element ``--h`` (um), at a
  random deformed state, with the numpy kernel and the compiled one on the same item, and
  the largest relative difference of the residual and tangent values.
* ``scene``: the whole scene at ``--scene-h`` to its peak (``stop = "peak"``), run as
  ``python -m fem run`` once with ``FEM_KERNEL=numpy`` and once with the compiled kernel,
  taking turns for ``--rounds`` rounds: wall time, increments, Newton iterations, F_peak and
  the ratio numpy / numba.

Needs numba (extra ``fast``); says so and exits without it.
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

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import machine_line, median_ms, table_head  # noqa: E402

from fem.physics import continuum_kernel  # noqa: E402
from fem.physics.solid import NearlyIncompressibleSolid  # noqa: E402
from fem.problem.scene import build, load_scene  # noqa: E402
from fem.solve.linsolve import single_threaded_blas  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "fem" / "scenes" / "paper_fig5_sigma5p5.toml"



def kernel_part(scene_path: Path, hs: list[float], repeat: int) -> None:
    print(table_head("h (um)", "elements", "DOFs", "kernel", "tangent + residual (ms)",
                     "residual (ms)", "numpy / this", "max rel. difference"))
    for h in hs:
        scene = load_scene(scene_path).updated({"mesh": {"surface_element": h * 1e-6}})
        built = build(scene)
        solid = next(it for it in built.model.items if isinstance(it, NearlyIncompressibleSolid))
        rng = np.random.default_rng(0)
        u = 0.02 * h * 1e-6 * rng.standard_normal(built.model.n_dofs)
        rows, ref = {}, None
        with single_threaded_blas():
            for kernel in ("numpy", "numba"):
                solid.kernel = kernel
                ev = solid.evaluate(u)  # warm-up (compilation, first-call allocations)
                t = median_ms(lambda s=solid, x=u: s.evaluate(x), repeat)
                r = median_ms(lambda s=solid, x=u: s.evaluate(x, False), repeat)
                diff = 0.0
                if ref is None:
                    ref = ev
                else:
                    diff = max(np.abs(ev.vector - ref.vector).max() / np.abs(ref.vector).max(),
                               np.abs(ev.matrix - ref.matrix).max() / np.abs(ref.matrix).max())
                rows[kernel] = (t, r, diff)
        for kernel, (t, r, diff) in rows.items():
            print(f"| {h:g} | {len(solid.geometry.dV)} | {built.model.n_dofs} | {kernel} | "
                  f"{t:.2f} | {r:.2f} | {rows['numpy'][0] / t:.2f} | {diff:.1e} |", flush=True)


def _run_scene(toml: Path, out: Path, kernel: str) -> dict:
    env = {**os.environ, "FEM_KERNEL": kernel, "OMP_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "fem", "run", str(toml), "--out", str(out),
                    "--quiet"], check=True, env=env, cwd=ROOT)
    wall = time.perf_counter() - t0
    s = json.loads((out / "summary.json").read_text())
    return {"wall": wall, "increments": s["increments"], "iterations": s["newton_iterations"],
            "F_peak": s["F_peak_N"], "fold": s.get("fold_detected"), "kernel": s.get("kernel")}


def scene_part(scene_path: Path, h: float, rounds: int) -> None:
    text = re.sub(r"(?m)^surface_element\s*=.*$", f"surface_element = {h * 1e-6!r}",
                  scene_path.read_text())
    text = re.sub(r"(?m)^stop\s*=.*\n", "", text).replace("[loading]\n",
                                                          '[loading]\nstop = "peak"\n', 1)
    print(table_head("round", "kernel", "wall time (s)", "increments", "Newton iterations",
                     "F_peak (nN)", "fold", "numpy / numba"))
    with tempfile.TemporaryDirectory() as tmp:
        toml = Path(tmp) / "scene.toml"
        toml.write_text(text)
        load_scene(toml)  # validated before anything runs
        for k in range(rounds):
            res = {}
            order = ("numpy", "numba") if k % 2 == 0 else ("numba", "numpy")
            for kernel in order:
                res[kernel] = _run_scene(toml, Path(tmp) / f"{kernel}{k}", kernel)
            for kernel in ("numpy", "numba"):
                r = res[kernel]
                print(f"| {k + 1} | {kernel} | {r['wall']:.1f} | {r['increments']} | "
                      f"{r['iterations']} | {r['F_peak'] * 1e9:.2f} | {r['fold']} | "
                      f"{res['numpy']['wall'] / r['wall']:.2f} |", flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", nargs="*", default=["kernel", "scene"], choices=["kernel", "scene"])
    p.add_argument("--h", type=float, nargs="*", default=[0.4, 0.25, 0.2], help="um")
    p.add_argument("--repeat", type=int, default=9)
    p.add_argument("--scene", type=Path, default=SCENE)
    p.add_argument("--scene-h", type=float, default=0.4, help="um")
    p.add_argument("--rounds", type=int, default=1)
    a = p.parse_args(argv)
    if continuum_kernel.KERNEL != "numba":
        print("numba is not installed (pip install -e '.[fast]'), or FEM_KERNEL=numpy: "
              "nothing to compare")
        return 0
    import numba

    print(machine_line("bench_continuum_kernel", a.scene.name, f"numba {numba.__version__}"))
    if "kernel" in a.part:
        kernel_part(a.scene, a.h, a.repeat)
    if "scene" in a.part:
        scene_part(a.scene, a.scene_h, a.rounds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
