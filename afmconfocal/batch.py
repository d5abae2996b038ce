"""Batch processing of a lab folder: find files, recognise their kind, analyse, tabulate.

Kinds of force files (recognised from their segments):

* ``calibration``: friction loops (``trace`` / ``retrace`` segments). All
  calibration files of a batch are pooled into one lateral calibration
  (``OUT/calibration.json``) unless one is given.
* ``lateral``: a lateral-translation segment (style ``lateral``, or an
  ``other`` segment after a pause); analysed with the calibration.
* ``adhesion``: extend and retract (pauses allowed); normal adhesion.
* confocal stacks (TIFF, HDF5, LIF) when :mod:`afmconfocal.confocal` is present.

Output: ``OUT/curves.csv`` (one row per curve: file, curve, kind, d_over_R,
v_m_per_s, F_peak_N, x_peak_m, plateau_N, W_ad_J_m2, E_star_Pa, flags, error),
a PNG per curve in ``OUT/plots/``, and ``OUT/summary.json``. A file that fails
gets its error in its row and the batch goes on.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import warnings
from collections import Counter
from collections.abc import Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.atomic import is_output_dir, output_lock, write_text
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
from afmconfocal.procpool import process_pool

__all__ = ["BatchSummary", "COLUMNS", "find_files", "classify", "run_batch", "probe_radius"]

#: Columns of ``curves.csv`` (SI units in the names).
COLUMNS = ["file", "curve", "kind", "d_over_R", "v_m_per_s", "F_peak_N", "x_peak_m",
           "plateau_N", "W_ad_J_m2", "E_star_Pa", "flags", "error"]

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
    #: output folders of runs found under the data folder and not searched
    skipped_outputs: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"files": self.files, "curves": self.curves, "failed": self.failed,
                "kinds": self.kinds, "calibration": self.calibration,
                "wall_time_s": self.wall_time_s, "table": str(self.table),
                "skipped_outputs": self.skipped_outputs}


def find_files(root: str | Path, skipped: list[Path] | None = None) -> list[Path]:
    """Force files and confocal stacks under ``root`` (recursive, sorted).

    ``.txt`` files count only when they are JPK text exports; other files (truth
    JSON, plots, tables) are not picked up, nor anything inside the output folder
    of a run (appended to ``skipped`` when given).
    """
    from afmconfocal.io.registry import detect_format

    root = Path(root)
    if root.is_file():
        return [root]
    out = []
    for p in sorted(_walk(root, skipped)):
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


def _walk(root: Path, skipped: list[Path] | None = None) -> Iterator[Path]:
    """Files under ``root``, not descending into output folders of a run (a batch's or a
    pipeline's ``--out`` inside the data folder) nor following folder symlinks."""
    for folder, dirs, names in os.walk(root):
        out = [d for d in dirs if is_output_dir(Path(folder) / d)]
        if skipped is not None:
            skipped.extend(Path(folder) / d for d in out)
        dirs[:] = [d for d in dirs if d not in out]
        for n in names:
            p = Path(folder) / n
            if p.is_file():
                yield p


def classify(curve: Curve) -> str:
    """``calibration``, ``lateral``, ``adhesion`` or ``unknown``."""
    if is_calibration_curve(curve):
        return "calibration"
    if is_lateral_curve(curve):
        return "lateral"
    kinds = set(curve.kinds)
    if "extend" in kinds and "retract" in kinds:
        return "adhesion"
    return "unknown"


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


def _plot_stems(files: Sequence[Path], root: Path) -> dict[Path, str]:
    """A unique file-name stem per file for its plots: its path below ``root`` joined by
    ``__``, with a short hash of the path when two paths give one stem (``a/x`` and
    ``a__x``)."""
    base = root if root.is_dir() else root.parent
    stems = {}
    for f in files:
        try:
            rel = f.relative_to(base)
        except ValueError:
            rel = Path(f.name)
        stems[f] = "__".join(rel.parts)
    count = Counter(stems.values())
    return {f: (st if count[st] == 1 else
                f"{st}.{hashlib.sha1(str(f).encode()).hexdigest()[:8]}")
            for f, st in stems.items()}


def _error(exc: BaseException) -> str:
    """A row's error text: the message, with the exception's kind when it is not one of
    the loaders' (which name the file and the problem)."""
    if isinstance(exc, LoaderError | ValueError) and str(exc):
        return str(exc)
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def _process(task: tuple) -> list[dict]:
    """Analyse one file (runs in a worker process); whatever it raises goes in its rows."""
    path = task[0]
    try:
        return _process_file(*task)
    except Exception as exc:  # one bad file never ends the batch (MemoryError included)
        return [_row(path, None, "unknown", error=f"{path}: {_error(exc)}")]


def _isolated(task: tuple) -> list[dict]:
    """:func:`_process` in a worker of its own: a file that kills its worker gets the row."""
    try:
        with process_pool(1) as pool:
            return pool.submit(_process, task).result()
    except BrokenProcessPool:
        return [_row(task[0], None, "unknown", error=f"{task[0]}: the worker process died on "
                     "this file (killed, or out of memory)")]


def _process_file(path: Path, root: Path, calibration, radius, speed, plots: Path,
                  make_plots: bool, load_opts: dict) -> list[dict]:
    rows: list[dict] = []
    name = path.name.lower()
    if name.endswith(STACK_SUFFIXES):
        return _process_stack(path, radius)
    try:
        curves = load(path, **load_opts)
    except LoaderError as exc:
        return [_row(path, None, "unknown", error=str(exc))]
    with curves:
        for i in range(len(curves)):
            try:
                rows.append(_process_curve(curves[i], i, path, root, calibration, radius, speed,
                                           plots, make_plots))
            except Exception as exc:  # the next curve may be fine
                rows.append(_row(path, i, "unknown", error=_error(exc)))
    return rows


def _process_curve(curve: Curve, i: int, path: Path, root: Path,
                   calibration: LateralCalibration | None, radius: float | None,
                   speed: float | None, plots: Path, make_plots: bool) -> dict:
    from afmconfocal import plots as plotting

    kind = classify(curve)
    png = plots.with_name(f"{plots.name}.curve{i}.png")  # plots: the file's plot stem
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
                    E_star_Pa=row.get("E_star_Pa"), flags=flags)
    return _row(path, i, kind, error="unrecognised segment pattern: " + "/".join(curve.kinds))


def _process_stack(path: Path, radius: float | None) -> list[dict]:
    try:
        from afmconfocal.confocal import analyse_stack
    except ImportError:
        return [_row(path, None, "confocal", error="confocal analysis not available")]
    try:
        frames = analyse_stack(path, radius=radius)
    except Exception as exc:  # IndexError, MemoryError...: the file's row, not the batch's end
        return [_row(path, None, "confocal", error=_error(exc))]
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
        except Exception:  # noqa: BLE001 - its error is reported by the file's own row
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
              spring_constant: float | None = None, sensitivity: float | None = None
              ) -> BatchSummary:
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
    """
    root, out = Path(root), Path(out)
    for name, v in (("radius", radius), ("lateral_speed", lateral_speed),
                    ("spring_constant", spring_constant), ("sensitivity", sensitivity)):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number (SI units), not {v!r}")
    if radius is not None and radius > 1e-3:  # µm typed where metres are meant
        raise ValueError(f"radius {radius:g} is in metres ({radius:g} m is implausible for a "
                         f"probe); for {radius:g} µm write {radius:g}e-6")
    with output_lock(out):
        return _run_batch(root, out, calibration, radius, lateral_speed, jobs, plots,
                          progress, spring_constant, sensitivity)


def _run_batch(root: Path, out: Path, calibration, radius, lateral_speed, jobs, plots,
               progress, spring_constant, sensitivity) -> BatchSummary:
    t0 = time.perf_counter()
    plot_dir = out / "plots"
    load_opts = {k: v for k, v in (("spring_constant", spring_constant),
                                   ("sensitivity", sensitivity)) if v is not None}
    skipped: list[Path] = []
    files = [f for f in find_files(root, skipped) if out.resolve() not in f.resolve().parents]
    stems = _plot_stems(files, root)
    summary = BatchSummary(files=len(files), skipped_outputs=[str(p) for p in skipped])
    if calibration is not None:
        cal = load_calibration(calibration)
        summary.calibration = str(calibration)
    else:
        cal, used = _calibrate(files, load_opts)
        if cal is not None:
            summary.calibration = str(cal.save(out / "calibration.json"))
    tasks = [(f, root, cal, probe_radius(f, root, radius), lateral_speed, plot_dir / stems[f],
              plots, load_opts) for f in files]
    rows: list[dict] = []
    bar = _progress(len(tasks), progress)
    if jobs > 1 and len(tasks) > 1:
        done = 0
        try:
            with process_pool(jobs) as pool:  # Ctrl-C: stop now, not after the queue
                for result in pool.map(_process, tasks,
                                       chunksize=max(1, len(tasks) // (8 * jobs))):
                    rows.extend(result)
                    done += 1
                    bar.update(1)
        except BrokenProcessPool:  # a worker was killed (out of memory?): find the file
            for task in tasks[done:]:
                rows.extend(_isolated(task))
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
