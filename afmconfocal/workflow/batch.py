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
contact_point_m, indentation_max_m, model, fit_rms_N, contact_time_s, flags, error),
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
from collections.abc import Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.io import LoaderError, load
from afmconfocal.io.records import Curve
from afmconfocal.io.registry import find_instrument_files, reference_stack
from afmconfocal.lateral.analysis import is_lateral_curve, lateral_record
from afmconfocal.lateral.calibration import (
    LateralCalibration,
    fit_lateral_calibration,
    is_calibration_curve,
    load_calibration,
    loops_from_curve,
)
from afmconfocal.util.atomic import output_lock, write_text
from afmconfocal.util.procpool import process_pool
from afmconfocal.workflow.cache import AnalysisCache, file_digest

__all__ = ["BatchResult", "BatchSummary", "COLUMNS", "FileScan", "StackOptions",
           "analyse_stack_file", "find_files", "classify", "reference_digest", "run_batch",
           "probe_radius"]

#: Columns of ``curves.csv`` (SI units in the names).
COLUMNS = ["file", "curve", "kind", "d_over_R", "v_m_per_s", "F_peak_N", "x_peak_m",
           "plateau_N", "W_ad_J_m2", "E_star_Pa", "E_Pa", "E_err_Pa", "contact_point_m",
           "indentation_max_m", "model", "fit_rms_N", "contact_time_s", "flags", "error"]
#: Columns an indentation fit fills (keys of IndentationFit.as_row()).
INDENTATION_COLUMNS = ("E_Pa", "E_err_Pa", "contact_point_m", "indentation_max_m", "model",
                       "fit_rms_N")


@dataclass(frozen=True)
class StackOptions:
    """How the batch analyses its confocal stacks (the ``[confocal]`` table of a pipeline,
    ``afmconfocal batch --skin-thickness-um``), checked once when made.

    Attributes
    ----------
    skin_thickness_m : float or None
        Unlabelled skin of the PDMS surface (no dye within this distance of a face), m: a
        stated property of the sample's labelling, like the probe radius. Fold sizes then
        use the closed slit's dye-free band of two skins
        (:func:`afmconfocal.confocal.pipeline.analyse_record`). None (the default): no
        skin, a dark line closing to a cusp.
    files : str
        Glob on a stack's name (relative to the batch folder, else its file name) the
        skin applies to; other stacks get none. Default every stack.
    """

    skin_thickness_m: float | None = None
    files: str = "*"

    def __post_init__(self) -> None:
        from afmconfocal.confocal.pipeline import _skin

        if self.skin_thickness_m is not None:
            _skin(self.skin_thickness_m)  # ValueError naming skin_thickness_m
            object.__setattr__(self, "skin_thickness_m", float(self.skin_thickness_m))
        if not isinstance(self.files, str) or not self.files:
            raise ValueError(f"files must be a non-empty glob, not {self.files!r}")

    def skin_for(self, path: str | Path, root: str | Path) -> float | None:
        """The skin thickness for the stack ``path`` of a batch over ``root``, m (None:
        none stated, or ``files`` does not match it)."""
        import fnmatch

        if self.skin_thickness_m is None:
            return None
        p = Path(path)
        try:
            name = p.resolve().relative_to(Path(root).resolve()).as_posix()
        except ValueError:
            name = p.name
        if fnmatch.fnmatch(name, self.files) or fnmatch.fnmatch(p.name, self.files):
            return self.skin_thickness_m
        return None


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
    #: The results in memory (not written by :meth:`to_dict`).
    result: BatchResult | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        return {"files": self.files, "curves": self.curves, "failed": self.failed,
                "kinds": self.kinds, "calibration": self.calibration,
                "wall_time_s": self.wall_time_s, "table": str(self.table),
                "skipped_outputs": self.skipped_outputs}


def find_files(root: str | Path, skipped: list[Path] | None = None) -> list[Path]:
    """Force files and confocal stacks under ``root`` (recursive, sorted).

    The format registry decides (:func:`afmconfocal.io.registry.find_instrument_files`):
    ``.txt`` files count only when they are JPK text exports; other files (truth JSON,
    plots, tables) are not picked up, nor anything inside the output folder of a run
    (appended to ``skipped`` when given).
    """
    return [p for p, _ in find_instrument_files(root, skipped=skipped)]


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


def _plot_name(plots: Path, curve: int) -> Path:
    """The PNG of one curve; ``plots`` is the file's plot stem (``OUT/plots/<stem>``)."""
    return plots.with_name(f"{plots.name}.curve{curve}.png")


def _error(exc: BaseException) -> str:
    """A row's error text: the message, with the exception's kind when it is not one of
    the loaders' (which name the file and the problem)."""
    if isinstance(exc, LoaderError | ValueError) and str(exc):
        return str(exc)
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


@dataclass
class FileScan:
    """One file, read once: finished rows, lateral records waiting for the calibration,
    friction loops for the pooled calibration, and a stack's analysis.

    Attributes
    ----------
    path : Path
        The file.
    rows : list of dict
        One row per curve (a stack: one row); lateral rows are finished by :func:`_finish`.
    lateral : dict of int to LateralRecord
        The lateral tests, by curve index.
    loops : list of (ndarray, ndarray)
        Friction loops (normal load N, loop half-width V) of the calibration curves.
    stack : StackAnalysis or None
        A confocal stack's analysis (None for force files, and for a stack read from the
        cache, whose ``frames`` table is kept instead).
    frames : DataFrame or None
        A confocal stack's per-frame table.
    cached : bool
        Read from the analysis cache.
    key : str or None
        Its analysis-cache key (content and options), when a cache is used.
    radius_m : float or None
        The probe radius the file was analysed with, m.
    skin_thickness_m : float or None
        The surface skin a stack was analysed with, m (:class:`StackOptions`).
    """

    path: Path
    rows: list[dict]
    lateral: dict = field(default_factory=dict)
    loops: list = field(default_factory=list)
    stack: object | None = None
    frames: pd.DataFrame | None = None
    cached: bool = False
    key: str | None = None
    radius_m: float | None = None
    skin_thickness_m: float | None = None


@dataclass
class BatchResult:
    """The batch in memory: the table written to ``curves.csv`` and what it was made of.

    Attributes
    ----------
    table : DataFrame
        One row per curve (columns :data:`COLUMNS`).
    calibration : LateralCalibration or None
        The lateral calibration used.
    lateral : dict of (str, int) to LateralResult
        Analysed lateral tests by ``(file, curve)``.
    stacks : dict of str to FileScan
        Confocal stacks by file (``stack`` or ``frames`` set).
    """

    table: pd.DataFrame
    calibration: LateralCalibration | None
    lateral: dict = field(default_factory=dict)
    stacks: dict = field(default_factory=dict)


def _scan(task: tuple) -> FileScan:
    """Read and analyse one file as far as it goes without the lateral calibration (runs in a
    worker process). Whatever a damaged file raises becomes its error row."""
    path, kind, root, mu, radius, speed, plots, make_plots, load_opts, indent, skin = task
    try:
        if kind == "stack":
            return _scan_stack(path, radius, skin)
        return _scan_curves(path, root, mu, radius, speed, plots, make_plots, load_opts, indent)
    except Exception as exc:  # one bad file never ends the batch (MemoryError included)
        return FileScan(path, [_row(path, None, "confocal" if kind == "stack" else "unknown",
                                    error=f"{path}: {_error(exc)}")])


def _isolated(task: tuple) -> FileScan:
    """:func:`_scan` in a worker of its own: a file that kills its worker gets the row."""
    try:
        with process_pool(1) as pool:
            return pool.submit(_scan, task).result()
    except BrokenProcessPool:
        return FileScan(task[0], [_row(task[0], None, "unknown", error=f"{task[0]}: the worker "
                                       "process died on this file (killed, or out of memory)")])


def _scan_curves(path: Path, root: Path, mu: float, radius: float | None,
                 speed: float | None, plots: Path, make_plots: bool, load_opts: dict,
                 indent: dict) -> FileScan:
    try:
        curves = load(path, **load_opts)
    except LoaderError as exc:
        return FileScan(path, [_row(path, None, "unknown", error=str(exc))])
    scan = FileScan(path, [])
    with curves:
        fitted = _indentation_map(curves, path, root, radius, plots, make_plots, indent) \
            if len(curves) > 1 else {}
        for i in range(len(curves)):
            if i in fitted:
                scan.rows.append(fitted[i])
                continue
            try:
                scan.rows.append(_scan_curve(scan, curves[i], i, path, root, mu, radius,
                                             speed, plots, make_plots, indent))
            except Exception as exc:  # the next curve may be fine
                scan.lateral.pop(i, None)
                scan.rows.append(_row(path, i, "unknown", error=_error(exc)))
    return scan


def _indentation_options(radius: float | None, indent: dict):
    from afmconfocal.indentation import IndentationOptions

    return IndentationOptions(radius_m=radius if radius is not None else float("nan"),
                              **indent.get("options", {}))


def _indentation_row(path: Path, i: int, fit, curve: Curve, flags: Sequence[str] = ()
                     ) -> dict:
    from afmconfocal.indentation.compare import contact_time_s

    values = fit.as_row()
    row = {k: values[k] for k in INDENTATION_COLUMNS}
    try:  # the approach time under load, for comparing with the rheometer at that time
        row["contact_time_s"] = contact_time_s(curve, fit.contact_point_m)
    except (LoaderError, ValueError):
        row["contact_time_s"] = float("nan")
    return _row(path, i, "indentation", **row, flags=";".join([*fit.flags, *flags]))


def _no_radius(path: Path, i: int | None, kind: str) -> dict:
    return _row(path, i, kind, error="no probe radius: pass --radius or put a probe.json "
                                     "with radius_m beside the files")


def _indentation_map(curves, path: Path, root: Path, radius: float | None, plots: Path,
                     make_plots: bool, indent: dict) -> dict[int, dict]:
    """Fit the indentation curves of a map / QI file at once; rows by curve index.

    Writes ``maps/<file>.modulus.csv`` (and ``.png`` with plots) beside ``plots/`` when
    the curves carry a grid. Curves of other kinds are left to :func:`_scan_curve`.
    """
    from afmconfocal.indentation import IndentationError, fit_curves
    from afmconfocal.indentation.classify import adhesion_checks
    from afmconfocal.indentation.maps import write_map

    loaded = []
    for i in range(len(curves)):
        try:
            loaded.append((i, curves[i]))
        except (LoaderError, ValueError):
            continue  # _scan_curve reports it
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
    for (i, c, extra), r in zip(picked, fits, strict=True):
        rows[i] = (_row(path, i, "indentation", error=str(r)) if isinstance(r, IndentationError)
                   else _indentation_row(path, i, r, c, extra))
    ok = [(i, c, r) for (i, c, _), r in zip(picked, fits, strict=True)
          if not isinstance(r, IndentationError)]
    write_map([c.metadata for _, c, _ in ok], [r for _, _, r in ok], [i for i, _, _ in ok],
              plots.parent.parent / "maps" / plots.name, title=path.name, plot=make_plots)
    return rows


def _scan_curve(scan: FileScan, curve: Curve, i: int, path: Path, root: Path, mu: float,
                radius: float | None, speed: float | None, plots: Path, make_plots: bool,
                indent: dict) -> dict:
    from afmconfocal.adhesion.plot import plot_adhesion_curve
    from afmconfocal.lateral.plot import plot_calibration

    kind, extra = _classify(curve, indent.get("kind"))
    png = _plot_name(plots, i)
    title = f"{path.name} [{i}]"
    if kind == "calibration":
        L, W = loops_from_curve(curve)
        scan.loops.append((L, W))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cal = fit_lateral_calibration(L, W, mu=mu)
        if make_plots:
            plot_calibration(cal, png, title=title)
        return _row(path, i, kind, flags=";".join(cal.warnings))
    if kind == "lateral":
        scan.lateral[i] = lateral_record(curve, speed_m_per_s=speed)
        return _row(path, i, kind)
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
        return _indentation_row(path, i, fit, curve, extra)
    if kind == "adhesion":
        if radius is None:
            return _row(path, i, kind, error="no probe radius: pass --radius or put a "
                                             "probe.json with radius_m beside the files")
        from afmconfocal.adhesion import analyse_adhesion

        res = analyse_adhesion(curve, radius=radius)
        row = res.as_row()
        if make_plots:
            plot_adhesion_curve(curve, png, title=title,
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


def analyse_stack_file(path: str | Path, radius: float | None,
                       skin_thickness_m: float | None = None):
    """The :class:`~afmconfocal.confocal.StackAnalysis` of a stack file, its depth from the
    pre-contact reference stack beside it (:func:`~afmconfocal.io.registry.reference_stack`)
    when there is one, else from far-field fits; fold sizes with the surface skin
    ``skin_thickness_m`` (m; None: none, :class:`StackOptions`).

    Raises
    ------
    LoaderError, ValueError
        An unreadable stack or reference, or one the analysis refuses.
    """
    from afmconfocal.confocal import analyse_record
    from afmconfocal.io import load_stack

    ref = reference_stack(path)
    return analyse_record(load_stack(path), radius=radius,
                          reference=None if ref is None else load_stack(ref),
                          skin_thickness_m=skin_thickness_m)


def reference_digest(path: str | Path) -> str | None:
    """SHA-256 of the stack's pre-contact reference file (None without one): what a stack's
    analysis depends on besides its own bytes and options."""
    ref = reference_stack(path)
    return None if ref is None else file_digest(ref)


def _scan_stack(path: Path, radius: float | None, skin: float | None = None) -> FileScan:
    try:
        res = analyse_stack_file(path, radius, skin)
    except (LoaderError, ValueError) as exc:
        return FileScan(path, [_row(path, None, "confocal", error=str(exc))])
    return FileScan(path, [_stack_row(path, res.table)], stack=res, frames=res.table)


def _stack_row(path: Path, frames: pd.DataFrame) -> dict:
    dR = frames["d_over_R"].median() if "d_over_R" in frames else None
    return _row(path, None, "confocal", d_over_R=dR, flags=f"frames={len(frames)}")


def _finish(scan: FileScan, calibration: LateralCalibration | None, plots: Path,
            make_plots: bool, radius: float | None, lateral: dict,
            plotted: dict[str, str]) -> list[dict]:
    """The file's rows with its lateral tests analysed by ``calibration`` and plotted (unless
    ``plotted``, PNG name → key, says the PNG was drawn from the same file and calibration)."""
    from afmconfocal.lateral.plot import plot_lateral

    rows = []
    for row in scan.rows:
        i = row["curve"]
        if row["kind"] != "lateral" or row["error"] or i not in scan.lateral:
            rows.append(row)
            continue
        path = scan.path
        if calibration is None:
            rows.append(_row(path, i, "lateral", error="no lateral calibration: pass "
                             "--calibration or include friction-loop files in the batch"))
            continue
        try:
            r = scan.lateral[i].analyse(calibration.alpha_N_per_V)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            rows.append(_row(path, i, "unknown", error=str(exc)))
            continue
        lateral[(str(path), i)] = r
        png = _plot_name(plots, i)
        key = f"{scan.key}:{calibration.alpha_N_per_V!r}" if scan.key else None
        if make_plots and (key is None or plotted.get(png.name) != key or not png.is_file()):
            plot_lateral(r, png, title=f"{path.name} [{i}]")
            plotted[png.name] = key
        dR = r.depth_m / radius if (r.depth_m is not None and radius) else None
        rows.append(_row(path, i, "lateral", d_over_R=dR, v_m_per_s=r.speed_m_per_s,
                         F_peak_N=r.F_peak_N, x_peak_m=r.x_peak_m, plateau_N=r.plateau_N,
                         flags=";".join(r.flags)))
    return rows


def _pooled_calibration(scans: Sequence[FileScan]) -> LateralCalibration | None:
    """One lateral calibration from the friction loops of every calibration file."""
    used = [s for s in scans if s.loops]
    if not used:
        return None
    loads = [L for s in used for L, _ in s.loops]
    widths = [W for s in used for _, W in s.loops]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fit_lateral_calibration(np.concatenate(loads), np.concatenate(widths),
                                       sources=[str(s.path) for s in used for _ in s.loops])


def _to_cache(scan: FileScan) -> tuple[dict, dict[str, np.ndarray]]:
    arrays: dict[str, np.ndarray] = {}
    lateral = {}
    for i, rec in scan.lateral.items():
        arrays[f"lateral{i}_x"], arrays[f"lateral{i}_signal"] = rec.x_m, rec.signal_V
        lateral[str(i)] = {"baseline_V": rec.baseline_V, "speed_m_per_s": rec.speed_m_per_s,
                           "depth_m": rec.depth_m, "flags": list(rec.flags)}
    for j, (L, W) in enumerate(scan.loops):
        arrays[f"loop{j}_L"], arrays[f"loop{j}_W"] = np.asarray(L), np.asarray(W)
    columns = []
    if scan.frames is not None:
        columns = [str(c) for c in scan.frames.columns]
        for j, c in enumerate(scan.frames.columns):
            col = scan.frames[c].to_numpy()
            arrays[f"frames{j}"] = col.astype(str) if col.dtype == object else col
    rows = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v)
             for k, v in r.items() if k != "file"} for r in scan.rows]
    return {"rows": rows, "lateral": lateral, "loops": len(scan.loops),
            "frames": columns}, arrays


def _from_cache(path: Path, meta: dict, arrays: dict[str, np.ndarray]) -> FileScan:
    from afmconfocal.lateral.analysis import LateralRecord

    rows = [_row(path, r.pop("curve"), r.pop("kind"), **r) for r in
            (dict(r) for r in meta["rows"])]
    lateral = {int(i): LateralRecord(arrays[f"lateral{i}_x"], arrays[f"lateral{i}_signal"],
                                     m["baseline_V"], m["speed_m_per_s"], m["depth_m"],
                                     tuple(m["flags"])) for i, m in meta["lateral"].items()}
    loops = [(arrays[f"loop{j}_L"], arrays[f"loop{j}_W"]) for j in range(meta["loops"])]
    frames = None
    if meta["frames"]:
        frames = pd.DataFrame({c: arrays[f"frames{j}"] for j, c in enumerate(meta["frames"])})
    return FileScan(path, rows, lateral, loops, frames=frames, cached=True)


def _cache_options(task: tuple) -> dict:
    """What a file's analysis depends on besides its bytes (not where it lies, so that a moved
    data folder is not analysed again; its plots, if any, are named as before)."""
    path, kind, root, mu, radius, speed, plots, make_plots, load_opts, indent, skin = task
    return {"kind": kind, "mu": mu, "radius_m": radius, "speed_m_per_s": speed,
            "load": load_opts, "indentation": indent,
            "plots": str(plots) if make_plots else None,
            "reference": reference_digest(path) if kind == "stack" else None,
            **skin_key(skin)}


def skin_key(skin_thickness_m: float | None) -> dict:
    """The skin's part of a stack analysis' cache key: only when one is stated, so the
    keys of analyses without a skin stay as they were."""
    return {} if skin_thickness_m is None else {"skin_thickness_m": skin_thickness_m}


def _scan_all(tasks: list[tuple], cache: AnalysisCache | None, jobs: int, progress: bool
              ) -> list[FileScan]:
    """Every file's scan, from the cache where its content and options are there."""
    scans: list[FileScan | None] = [None] * len(tasks)
    keys: list[str | None] = [None] * len(tasks)
    todo = []
    for n, task in enumerate(tasks):
        if cache is not None:
            path = task[0]
            try:
                keys[n] = cache.key(path, _cache_options(task))
            except OSError:
                keys[n] = None
            hit = cache.get(keys[n]) if keys[n] else None
            if hit is not None:
                try:
                    scans[n] = _from_cache(path, *hit)
                    continue
                except (KeyError, TypeError, ValueError):
                    pass
        todo.append(n)
    bar = _progress(len(tasks), progress)
    bar.update(len(tasks) - len(todo))
    if jobs > 1 and len(todo) > 1:
        finished = 0
        try:
            with process_pool(jobs) as pool:  # Ctrl-C: stop now, not after the queue
                done = pool.map(_scan, [tasks[n] for n in todo],
                                chunksize=max(1, len(todo) // (8 * jobs)))
                for n, scan in zip(todo, done, strict=True):
                    scans[n] = scan
                    finished += 1
                    bar.update(1)
        except BrokenProcessPool:  # a worker was killed (out of memory?): find the file
            for n in todo[finished:]:
                scans[n] = _isolated(tasks[n])
                bar.update(1)
    else:
        for n in todo:
            scans[n] = _scan(tasks[n])
            bar.update(1)
    bar.close()
    if cache is not None:
        for n in todo:
            scan = scans[n]
            if keys[n] and not any(r["error"] for r in scan.rows):  # failures are retried
                cache.put(keys[n], *_to_cache(scan))
    for scan, task, key in zip(scans, tasks, keys, strict=True):
        scan.radius_m, scan.key, scan.skin_thickness_m = task[4], key, task[10]
    return scans  # type: ignore[return-value]


def run_batch(root: str | Path, out: str | Path, *, calibration: str | Path | None = None,
              radius: float | None = None, lateral_speed: float | None = None,
              jobs: int = 1, plots: bool = True, progress: bool = True,
              spring_constant: float | None = None, sensitivity: float | None = None,
              kind: str | None = None, indentation: dict | None = None,
              cache: str | Path | None = None,
              confocal: StackOptions | None = None) -> BatchSummary:
    """Process every file under ``root`` into ``out`` (see the module docstring).

    Each file is read once: lateral tests are kept as :class:`~afmconfocal.lateral.LateralRecord`
    until the friction loops of every calibration file are pooled, then analysed. The results
    are in memory too, as ``summary.result`` (:class:`BatchResult`).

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
    cache : str or Path, optional
        Folder of an :class:`~afmconfocal.workflow.cache.AnalysisCache`: files whose content
        and options were analysed before are read from it, not analysed again.
    confocal : StackOptions, optional
        How the confocal stacks are analysed (the surface skin); default
        ``StackOptions()``: no skin.
    """
    root, out = Path(root), Path(out)
    if confocal is None:
        confocal = StackOptions()
    elif not isinstance(confocal, StackOptions):
        raise ValueError(f"confocal must be a StackOptions, not {confocal!r}")
    for name, v in (("radius", radius), ("lateral_speed", lateral_speed),
                    ("spring_constant", spring_constant), ("sensitivity", sensitivity)):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number (SI units), not {v!r}")
    if radius is not None and radius > 1e-3:  # µm typed where metres are meant
        raise ValueError(f"radius {radius:g} is in metres ({radius:g} m is implausible for a "
                         f"probe); for {radius:g} µm write {radius:g}e-6")
    if kind not in (None, "indentation", "adhesion"):
        raise ValueError(f"kind must be 'indentation' or 'adhesion', got {kind!r}")
    indent = {"kind": kind, "options": dict(indentation or {})}
    _indentation_options(1.0, indent)  # bad options fail here, once, not per curve
    with output_lock(out):
        return _run_batch(root, out, calibration, radius, lateral_speed, jobs, plots, progress,
                          spring_constant, sensitivity, indent, cache, confocal)


def _run_batch(root: Path, out: Path, calibration, radius, lateral_speed, jobs, plots,
               progress, spring_constant, sensitivity, indent, cache,
               confocal: StackOptions) -> BatchSummary:
    t0 = time.perf_counter()
    plot_dir = out / "plots"
    load_opts = {k: v for k, v in (("spring_constant", spring_constant),
                                   ("sensitivity", sensitivity)) if v is not None}
    skipped: list[Path] = []
    # a pre-contact reference stack is read with its stack (:func:`_scan_stack`)
    found = [(f, k) for f, k in find_instrument_files(root, exclude=out, skipped=skipped)
             if k != "reference"]
    stems = _plot_stems([f for f, _ in found], root)
    summary = BatchSummary(files=len(found), skipped_outputs=[str(p) for p in skipped])
    given = load_calibration(calibration) if calibration is not None else None
    mu = given.mu_ref if given is not None else 0.4
    tasks = [(f, file_kind, root, mu, probe_radius(f, root, radius), lateral_speed,
              plot_dir / stems[f], plots, load_opts, indent,
              confocal.skin_for(f, root) if file_kind == "stack" else None)
             for f, file_kind in found]
    scans = _scan_all(tasks, None if cache is None else AnalysisCache(cache), jobs, progress)
    if given is not None:
        cal = given
        summary.calibration = str(calibration)
    else:
        cal = _pooled_calibration(scans)
        if cal is not None:
            summary.calibration = str(cal.save(out / "calibration.json"))
    result = BatchResult(pd.DataFrame(), cal)
    rows: list[dict] = []
    index = plot_dir / ".plot-keys.json"
    try:
        plotted = json.loads(index.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        plotted = {}
    for scan, task in zip(scans, tasks, strict=True):
        rows += _finish(scan, cal, task[6], plots, scan.radius_m, result.lateral, plotted)
        if scan.frames is not None:
            result.stacks[str(scan.path)] = scan
    table = pd.DataFrame(rows, columns=COLUMNS)
    table["curve"] = table["curve"].astype("Int64")
    result.table = table
    if plots and plot_dir.is_dir():
        write_text(index, json.dumps({k: v for k, v in plotted.items() if v}, indent=0))
    summary.table = _write_table(table, out / "curves.csv")
    summary.curves = len(table)
    summary.failed = sorted({r["file"] for r in rows if r["error"]})
    summary.kinds = {str(k): int(v) for k, v in table["kind"].value_counts().items()}
    summary.wall_time_s = time.perf_counter() - t0
    summary.result = result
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
