"""Batch processing of a lab folder: find files, recognise their kind, analyse, tabulate.

Kinds of force files (recognised from their segments):

* ``calibration``: friction loops (``trace`` / ``retrace`` segments). All
  calibration files of a batch are pooled into one lateral calibration
  (``OUT/calibration.json``) unless one is given.
* ``lateral``: a lateral-translation segment (style ``lateral``, or an
  ``other`` segment after a pause); analysed with the calibration.
* ``adhesion``: extend and retract (pauses allowed) of an adhesive contact (the approach
  jumps in: :func:`afmconfocal.indentation.classify.adhesion_check`); normal adhesion (JKR)
  from the retract, and E from a JKR fit of the approach (``model`` = ``jkr``).
* ``indentation``: an approach without adhesion while loading; Young's modulus and
  contact point from a Hertz / Sneddon fit (:mod:`afmconfocal.indentation`). Force maps
  and QI files are fitted in one vectorised fit and get ``OUT/maps/<file>.modulus.csv``
  and ``.png`` (modulus and contact-point height over the grid; no PNG per curve for
  them). ``kind=`` forces
  ``indentation`` or ``adhesion`` for every approach/retract curve.
* confocal stacks (TIFF, HDF5, LIF) when :mod:`afmconfocal.confocal` is present.

Output: ``OUT/curves.csv`` (one row per curve: file, curve, kind, d_over_R,
v_m_per_s, F_peak_N, x_peak_m, plateau_N, W_ad_J_m2, E_star_Pa, E_Pa, E_err_Pa,
contact_point_m, indentation_max_m, model, fit_rms_N, flags, error),
a PNG per curve in ``OUT/plots/``, and ``OUT/summary.json``. A file that fails
gets its error in its row and the batch goes on.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.atomic import write_text
from afmconfocal.calibrate import (
    LateralCalibration,
    fit_lateral_calibration,
    is_calibration_curve,
    load_calibration,
    loops_from_curve,
)
from afmconfocal.io import LoaderError, load
from afmconfocal.io.records import Curve
from afmconfocal.lateral import analyse_lateral, is_lateral_curve

__all__ = ["BatchSummary", "COLUMNS", "find_files", "classify", "run_batch", "probe_radius"]

#: Columns of ``curves.csv`` (SI units in the names).
COLUMNS = ["file", "curve", "kind", "d_over_R", "v_m_per_s", "F_peak_N", "x_peak_m",
           "plateau_N", "W_ad_J_m2", "E_star_Pa", "E_Pa", "E_err_Pa", "contact_point_m",
           "indentation_max_m", "model", "fit_rms_N", "flags", "error"]
#: Columns an indentation fit fills (keys of IndentationFit.as_row()).
INDENTATION_COLUMNS = ("E_Pa", "E_err_Pa", "contact_point_m", "indentation_max_m", "model",
                       "fit_rms_N")

FORCE_SUFFIXES = (".jpk-force", ".jpk-force-map", ".jpk-qi-data", ".jpk-qi-series", ".txt")
STACK_SUFFIXES = (".tif", ".tiff", ".h5", ".hdf5", ".lif")


@dataclass
class BatchSummary:
    """What a batch did."""

    files: int = 0
    curves: int = 0
    failed: list[str] = field(default_factory=list)
    kinds: dict[str, int] = field(default_factory=dict)
    calibration: str | None = None
    wall_time_s: float = 0.0
    table: Path | None = None

    def to_dict(self) -> dict:
        return {"files": self.files, "curves": self.curves, "failed": self.failed,
                "kinds": self.kinds, "calibration": self.calibration,
                "wall_time_s": self.wall_time_s, "table": str(self.table)}


def find_files(root: str | Path) -> list[Path]:
    """Force files and confocal stacks under ``root`` (recursive, sorted).

    ``.txt`` files count only when they are JPK text exports; other files (truth
    JSON, plots, tables) are not picked up.
    """
    from afmconfocal.io.registry import detect_format

    root = Path(root)
    if root.is_file():
        return [root]
    out = []
    for p in sorted(root.rglob("*")):
        if not p.is_file():
            continue
        name = p.name.lower()
        if name.endswith(FORCE_SUFFIXES):
            if name.endswith(".txt"):
                try:
                    detect_format(p)
                except LoaderError:
                    continue
            out.append(p)
        elif name.endswith(STACK_SUFFIXES):
            out.append(p)
    return out


def classify(curve: Curve, kind: str | None = None) -> str:
    """``calibration``, ``lateral``, ``adhesion``, ``indentation`` or ``unknown``.

    ``kind`` (``indentation`` or ``adhesion``) is taken for every curve with an approach
    and a retract; otherwise the approach decides (see the module docstring).
    """
    return _classify(curve, kind)[0]


def _classify(curve: Curve, kind: str | None = None, check=None) -> tuple[str, list[str]]:
    """The kind and, for an indentation, its extra flags (``retract_adhesion``).

    ``check``: the curve's precomputed adhesion check (or the error it gave), if any.
    """
    if is_calibration_curve(curve):
        return "calibration", []
    if is_lateral_curve(curve):
        return "lateral", []
    kinds = set(curve.kinds)
    if "extend" in kinds and "retract" in kinds:
        from afmconfocal.indentation import IndentationError
        from afmconfocal.indentation.classify import adhesion_check

        try:
            if isinstance(check, Exception):
                raise check
            check = check or adhesion_check(curve)
        except (IndentationError, LoaderError, ValueError):
            # not readable as an approach: the analysis of the kind says why
            return kind or "adhesion", []
        flags = ["retract_adhesion"] if check.retract_adhesion else []
        if kind is not None:
            return kind, flags
        return ("adhesion", []) if check.adhesive else ("indentation", flags)
    if "extend" in kinds:
        return "indentation", []
    return "unknown", []


def probe_radius(path: Path, root: Path, default: float | None) -> float | None:
    """Probe radius in m: ``default`` if given, else ``radius_m`` of the nearest
    ``probe.json`` in the file's folder or a parent up to ``root``."""
    if default is not None:
        return default
    folder = path.parent
    root = root if root.is_dir() else root.parent
    while True:
        pj = folder / "probe.json"
        if pj.is_file():
            try:
                return float(json.loads(pj.read_text())["radius_m"])
            except (ValueError, KeyError, TypeError) as exc:
                raise ValueError(f"{pj}: needs a number 'radius_m' ({exc})") from None
        if folder == root or folder.parent == folder:
            return None
        folder = folder.parent


def _row(path: Path, curve: int | None, kind: str, **values) -> dict:
    row = dict.fromkeys(COLUMNS)
    row.update({"file": str(path), "curve": curve, "kind": kind, "flags": "", "error": ""})
    row.update(values)
    return row


def _plot_name(plots: Path, path: Path, root: Path, curve: int) -> Path:
    try:
        rel = path.relative_to(root if root.is_dir() else root.parent)
    except ValueError:
        rel = Path(path.name)
    stem = "__".join(rel.parts)
    return plots / f"{stem}.curve{curve}.png"


def _process(task: tuple) -> list[dict]:
    """Analyse one file (runs in a worker process)."""
    path, root, calibration, radius, speed, plots, make_plots, load_opts, indent = task
    rows: list[dict] = []
    name = path.name.lower()
    if name.endswith(STACK_SUFFIXES):
        return _process_stack(path, radius)
    try:
        curves = load(path, **load_opts)
    except LoaderError as exc:
        return [_row(path, None, "unknown", error=str(exc))]
    with curves:
        fitted = _indentation_map(curves, path, root, radius, plots, make_plots, indent) \
            if len(curves) > 1 else {}
        for i in range(len(curves)):
            if i in fitted:
                rows.append(fitted[i])
                continue
            try:
                rows.append(_process_curve(curves[i], i, path, root, calibration, radius, speed,
                                           plots, make_plots, indent))
            except (LoaderError, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
                rows.append(_row(path, i, "unknown", error=str(exc)))
    return rows


def _indentation_options(radius: float | None, indent: dict):
    from afmconfocal.indentation import IndentationOptions

    return IndentationOptions(radius_m=radius if radius is not None else float("nan"),
                              **indent.get("options", {}))


def _indentation_row(path: Path, i: int, fit, flags: Sequence[str] = ()) -> dict:
    values = fit.as_row()
    row = {k: values[k] for k in INDENTATION_COLUMNS}
    return _row(path, i, "indentation", **row, flags=";".join([*fit.flags, *flags]))


def _no_radius(path: Path, i: int | None, kind: str) -> dict:
    return _row(path, i, kind, error="no probe radius: pass --radius or put a probe.json "
                                     "with radius_m beside the files")


def _indentation_map(curves, path: Path, root: Path, radius: float | None, plots: Path,
                     make_plots: bool, indent: dict) -> dict[int, dict]:
    """Fit the indentation curves of a map / QI file at once; rows by curve index.

    Writes ``maps/<file>.modulus.csv`` (and ``.png`` with plots) beside ``plots/`` when
    the curves carry a grid. Curves of other kinds are left to :func:`_process_curve`.
    """
    from afmconfocal.indentation import IndentationError, fit_curves
    from afmconfocal.indentation.classify import adhesion_checks
    from afmconfocal.indentation.maps import write_map

    loaded = []
    for i in range(len(curves)):
        try:
            loaded.append((i, curves[i]))
        except (LoaderError, ValueError):
            continue  # _process_curve reports it
    checks = adhesion_checks([c for _, c in loaded])  # the baselines of all curves at once
    picked = []
    for (i, c), check in zip(loaded, checks, strict=True):
        try:
            kind, extra = _classify(c, indent.get("kind"), check)
        except (LoaderError, ValueError):
            continue
        if kind == "indentation":
            picked.append((i, c, extra))
    if not picked:
        return {}
    if radius is None:
        return {i: _no_radius(path, i, "indentation") for i, _, _ in picked}
    opts = _indentation_options(radius, indent)
    fits = fit_curves([c for _, c, _ in picked], opts)
    rows = {}
    for (i, _, extra), r in zip(picked, fits, strict=True):
        rows[i] = (_row(path, i, "indentation", error=str(r))
                   if isinstance(r, IndentationError) else _indentation_row(path, i, r, extra))
    stem = _plot_name(plots.parent / "maps", path, root, 0).name.removesuffix(".curve0.png")
    ok = [(i, c, r) for (i, c, _), r in zip(picked, fits, strict=True)
          if not isinstance(r, IndentationError)]
    write_map([c.metadata for _, c, _ in ok], [r for _, _, r in ok], [i for i, _, _ in ok],
              plots.parent / "maps" / stem, title=path.name, plot=make_plots)
    return rows


def _process_curve(curve: Curve, i: int, path: Path, root: Path,
                   calibration: LateralCalibration | None, radius: float | None,
                   speed: float | None, plots: Path, make_plots: bool,
                   indent: dict | None = None) -> dict:
    from afmconfocal import plots as plotting

    indent = indent or {}
    kind, extra = _classify(curve, indent.get("kind"))
    png = _plot_name(plots, path, root, i)
    title = f"{path.name} [{i}]"
    if kind == "calibration":
        L, W = loops_from_curve(curve)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cal = fit_lateral_calibration(L, W, mu=calibration.mu_ref if calibration else 0.4)
        if make_plots:
            plotting.plot_calibration(cal, png, title=title)
        return _row(path, i, kind, flags=";".join(cal.warnings))
    if kind == "lateral":
        if calibration is None:
            return _row(path, i, kind, error="no lateral calibration: pass --calibration or "
                                             "include friction-loop files in the batch")
        r = analyse_lateral(curve, alpha_N_per_V=calibration.alpha_N_per_V,
                            speed_m_per_s=speed)
        if make_plots:
            plotting.plot_lateral(r, png, title=title)
        dR = r.depth_m / radius if (r.depth_m is not None and radius) else None
        return _row(path, i, kind, d_over_R=dR, v_m_per_s=r.speed_m_per_s, F_peak_N=r.F_peak_N,
                    x_peak_m=r.x_peak_m, plateau_N=r.plateau_N, flags=";".join(r.flags))
    if kind == "indentation":
        if radius is None:
            return _no_radius(path, i, kind)
        from afmconfocal.indentation import approach_arrays, fit_approaches

        opts = _indentation_options(radius, indent)
        h, f, k, _ = approach_arrays(curve)
        fit = fit_approaches([h], [f], k, opts)[0]
        if make_plots:
            from afmconfocal.indentation.plot import plot_indentation_fit

            plot_indentation_fit(h, f, k, fit, opts, png, title=title)
        return _indentation_row(path, i, fit, extra)
    if kind == "adhesion":
        if radius is None:
            return _row(path, i, kind, error="no probe radius: pass --radius or put a "
                                             "probe.json with radius_m beside the files")
        try:
            from afmconfocal.adhesion import analyse_adhesion
        except ImportError:  # pragma: no cover - the adhesion package ships with afmconfocal
            return _row(path, i, kind, error="adhesion analysis not available")
        res = analyse_adhesion(curve, radius=radius)
        row = res.as_row()
        if make_plots:
            plotting.plot_adhesion_curve(curve, png, title=title,
                                         pull_off_N=row.get("F_pull_off_N"))
        flags = row.get("flags", "")
        if isinstance(flags, list | tuple):
            flags = ";".join(flags)
        return _row(path, i, kind, W_ad_J_m2=row.get("W_ad_J_m2"),
                    E_star_Pa=row.get("E_star_Pa"), flags=flags,
                    **_jkr_approach_columns(curve, radius, indent))
    return _row(path, i, kind, error="unrecognised segment pattern: " + "/".join(curve.kinds))


def _jkr_approach_columns(curve: Curve, radius: float, indent: dict) -> dict:
    """E, contact point, depth and RMS of the JKR fit of an adhesive approach
    (``model`` = ``jkr``); empty when the approach cannot be fitted."""
    from afmconfocal.indentation import IndentationError, approach_arrays, fit_jkr_approach

    try:
        h, f, k, _ = approach_arrays(curve)
        r = fit_jkr_approach(h, f, spring_constant=k, radius_m=radius,
                             poisson_ratio=indent.get("options", {}).get("poisson_ratio", 0.5))
    except (IndentationError, LoaderError, ValueError):
        return {}
    if r.flags:
        return {}
    return {"E_Pa": r.E_Pa, "E_err_Pa": r.E_err_Pa, "contact_point_m": r.contact_point_m,
            "indentation_max_m": r.indentation_max_m, "model": "jkr", "fit_rms_N": r.fit_rms_N}


def _process_stack(path: Path, radius: float | None) -> list[dict]:
    try:
        from afmconfocal.confocal import analyse_stack
    except ImportError:
        return [_row(path, None, "confocal", error="confocal analysis not available")]
    try:
        frames = analyse_stack(path, radius=radius)
    except (LoaderError, ValueError) as exc:
        return [_row(path, None, "confocal", error=str(exc))]
    dR = frames["d_over_R"].median() if "d_over_R" in frames else None
    return [_row(path, None, "confocal", d_over_R=dR,
                 flags=f"frames={len(frames)}")]


def _calibrate(files: Sequence[Path], load_opts: dict) -> tuple[LateralCalibration | None,
                                                                 list[Path]]:
    """Pool the friction loops of every calibration file found."""
    loads, widths, used = [], [], []
    for p in files:
        if not p.name.lower().endswith(FORCE_SUFFIXES):
            continue
        try:
            with load(p, **load_opts) as curves:
                for c in curves:
                    if is_calibration_curve(c):
                        L, W = loops_from_curve(c)
                        loads.append(L)
                        widths.append(W)
                        used.append(p)
        except (LoaderError, ValueError):
            continue
    if not loads:
        return None, []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cal = fit_lateral_calibration(np.concatenate(loads), np.concatenate(widths),
                                      sources=[str(p) for p in used])
    return cal, used


def run_batch(root: str | Path, out: str | Path, *, calibration: str | Path | None = None,
              radius: float | None = None, lateral_speed: float | None = None,
              jobs: int = 1, plots: bool = True, progress: bool = True,
              spring_constant: float | None = None, sensitivity: float | None = None,
              kind: str | None = None, indentation: dict | None = None) -> BatchSummary:
    """Process every file under ``root`` into ``out`` (see the module docstring).

    Parameters
    ----------
    root : str or Path
        A folder (searched recursively) or one file.
    out : str or Path
        Output folder.
    calibration : str or Path, optional
        Lateral calibration JSON; default: pooled from the calibration files found.
    radius : float, optional
        Probe radius, m; default: ``probe.json`` beside the files.
    lateral_speed : float, optional
        Stage speed, m/s, for lateral tests without a stage channel or planned move.
    jobs : int
        Worker processes (1: in this process).
    kind : {"indentation", "adhesion"}, optional
        Analyse every approach/retract curve as this kind (default: recognised per curve).
    indentation : dict, optional
        :class:`~afmconfocal.indentation.IndentationOptions` fields for the indentation
        fits (``model``, ``poisson_ratio``, ``max_depth_m``, …; the radius is ``radius``).
    """
    t0 = time.perf_counter()
    if kind not in (None, "indentation", "adhesion"):
        raise ValueError(f"kind must be 'indentation' or 'adhesion', got {kind!r}")
    indent = {"kind": kind, "options": dict(indentation or {})}
    _indentation_options(1.0, indent)  # bad options fail here, once, not per curve
    root, out = Path(root), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plot_dir = out / "plots"
    load_opts = {k: v for k, v in (("spring_constant", spring_constant),
                                   ("sensitivity", sensitivity)) if v is not None}
    files = [f for f in find_files(root) if out.resolve() not in f.resolve().parents]
    summary = BatchSummary(files=len(files))
    if calibration is not None:
        cal = load_calibration(calibration)
        summary.calibration = str(calibration)
    else:
        cal, used = _calibrate(files, load_opts)
        if cal is not None:
            summary.calibration = str(cal.save(out / "calibration.json"))
    tasks = [(f, root, cal, probe_radius(f, root, radius), lateral_speed, plot_dir, plots,
              load_opts, indent) for f in files]
    rows: list[dict] = []
    bar = _progress(len(tasks), progress)
    if jobs > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for result in pool.map(_process, tasks, chunksize=max(1, len(tasks) // (8 * jobs))):
                rows.extend(result)
                bar.update(1)
    else:
        for task in tasks:
            rows.extend(_process(task))
            bar.update(1)
    bar.close()
    table = pd.DataFrame(rows, columns=COLUMNS)
    table["curve"] = table["curve"].astype("Int64")
    summary.table = _write_table(table, out / "curves.csv")
    summary.curves = len(table)
    summary.failed = sorted({r["file"] for r in rows if r["error"]})
    summary.kinds = {str(k): int(v) for k, v in table["kind"].value_counts().items()}
    summary.wall_time_s = time.perf_counter() - t0
    write_text(out / "summary.json", json.dumps(summary.to_dict(), indent=1) + "\n")
    return summary


def _write_table(table: pd.DataFrame, path: Path) -> Path:
    return write_text(path, table.to_csv(index=False))


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool):
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit="file", desc="batch", disable=None)


def default_jobs() -> int:
    """Worker processes to use by default: the CPUs available, at most 4."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        n = os.cpu_count() or 1
    return max(1, min(4, n))
