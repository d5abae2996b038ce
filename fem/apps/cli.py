"""``fem`` command line: ``fem run SCENE.toml --out DIR`` and ``fem plot DIR``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["main"]


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from fem.post.output import Recorder, write_outputs
    from fem.problem.scene import build, load_scene
    from fem.solve.solver import run

    out = Path(args.out)
    if out.exists() and not out.is_dir():  # before the simulation, not hours after it
        raise ValueError(f"--out {out}: exists and is not a folder")
    scene = load_scene(args.scene)
    out.mkdir(parents=True, exist_ok=True)
    if args.linear_solver:
        scene = scene.updated({"solver": {"linear_solver": args.linear_solver}})
    built = build(scene)
    print(f"fem: {built.mesh.describe()}; linear solver {built.model.linear.name}",
          file=sys.stderr)
    rec = Recorder(built, scene.output.snapshot_interval)
    t_end = built.path.t_end
    with tqdm(total=t_end, unit="s", disable=args.quiet, desc="fem",
              bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]") as bar:
        def progress(t: float) -> None:
            bar.update(t - bar.n)
        result = run(built.model, built.path, built.options, on_converged=rec, progress=progress)
    s = write_outputs(args.out, built, result, rec)
    peak = "n/a" if s["F_peak_N"] is None else f"{s['F_peak_N']:.4g} N at {s['x_peak_m']:.3g} m"
    print(f"fem: {result.message}; {result.increments} increments, {result.newton_iterations} "
          f"Newton iterations, {result.wall_time:.1f} s; F_peak {peak}; wrote {args.out}",
          file=sys.stderr)
    return 0 if result.success else 1


def _plot(args: argparse.Namespace) -> int:
    from fem.post.plot import plot_run

    path = plot_run(args.dir, out=args.output, window=args.window * 1e-6)
    print(f"fem: wrote {path}", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``fem`` command line; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="fem",
        description="Plane-strain FE model of a rigid circular probe indenting and sliding "
                    "on an incompressible neo-Hookean substrate.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run a scene file (TOML, SI units)",
                       description="Run SCENE.toml; writes DIR/summary.json, DIR/history.csv "
                                   "and DIR/result.h5. Exit status 1 if the run stopped early "
                                   "(the last converged state is still written).")
    p.add_argument("scene", help="scene file (.toml)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--linear-solver",
                   choices=["auto", "banded", "superlu", "pardiso", "banded+pardiso"],
                   help="override [solver] linear_solver")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)
    q = sub.add_parser("plot", help="plot F_L against x and eps_xx snapshots of a run",
                       description="Draw lateral force vs probe travel and LE11 snapshots "
                                   "(paper Fig. 3 style) from DIR/history.csv and DIR/result.h5.")
    q.add_argument("dir", metavar="DIR", help="output directory of 'fem run'")
    q.add_argument("-o", "--output", help="figure file (default DIR/fig3.png)")
    q.add_argument("--window", type=float, default=30.0,
                   help="width of the snapshot window around the probe in um (default 30)")
    q.set_defaults(func=_plot)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt as exc:  # nothing of the interrupted run is written
        print(f"fem: {exc or 'interrupted'}", file=sys.stderr)
        return 130
    except (OSError, ValueError) as exc:
        print(f"fem: error: {exc}", file=sys.stderr)
        return 2
