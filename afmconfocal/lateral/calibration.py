"""Lateral force calibration by the assumed-friction-coefficient method.

On a reference pair with a known (assumed) friction coefficient μ (a glass
sphere on clean glass, μ = 0.4), the friction-loop half-width
``W_V = (V_trace − V_retrace)/2`` (V) grows linearly with the normal load L
(N): ``W_V = (μ/α)·L + c`` (Amontons with adhesion). A straight-line fit gives
the slope s and intercept c, hence the lateral calibration **α = μ/s** (N/V)
and the adhesion estimate **F_adh = c/s** (N). See
``reference/adhesion-and-friction.md`` §10.1.

Inputs: JPK force files whose segments hold the loops (styles ``trace`` and
``retrace``, the normal load from each segment's setpoint, spring constant and
sensitivity: ``L = k·s·V_setpoint`` for relative setpoints), or a CSV with
columns ``load_N,trace_V,retrace_V`` (one row per sample of a loop; rows of
one load share the same ``load_N``) or ``load_N,halfwidth_V`` (one row per
loop). The result is saved as a small JSON that later steps read.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.io import LoaderError, load
from afmconfocal.io.records import Curve
from afmconfocal.util.atomic import write_text

__all__ = [
    "LateralCalibration",
    "CalibrationWarning",
    "loop_halfwidth",
    "fit_lateral_calibration",
    "loops_from_curve",
    "calibrate_from_files",
    "calibrate_from_csv",
    "load_calibration",
    "MU_GLASS",
]

#: Assumed friction coefficient of a glass sphere on clean glass.
MU_GLASS = 0.4


class CalibrationWarning(UserWarning):
    """The half-width is not linear in the load, or the fit is poorly determined."""


@dataclass(frozen=True)
class LateralCalibration:
    """Result of a friction-loop calibration (SI units).

    Attributes
    ----------
    alpha_N_per_V : float
        Lateral calibration factor α = μ/slope, N/V: ``F_L = α·V_lateral``.
    alpha_ci95_N_per_V : tuple of float
        95 % confidence interval of α from the slope's standard error.
    mu_ref : float
        The assumed friction coefficient.
    slope_V_per_N, intercept_V : float
        The straight-line fit of half-width (V) against load (N).
    adhesion_N : float
        ``F_adh = intercept/slope``, N.
    r_squared : float
        Coefficient of determination of the line.
    loads_N, halfwidths_V : tuple of float
        The points fitted.
    warnings : tuple of str
        Non-linearity and conditioning warnings.
    sources : tuple of str
        Input files.
    """

    alpha_N_per_V: float
    alpha_ci95_N_per_V: tuple[float, float]
    mu_ref: float
    slope_V_per_N: float
    intercept_V: float
    adhesion_N: float
    r_squared: float
    loads_N: tuple[float, ...]
    halfwidths_V: tuple[float, ...]
    warnings: tuple[str, ...] = ()
    sources: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict:
        """JSON-ready dictionary (units in the key names)."""
        d = asdict(self)
        d["alpha_ci95_N_per_V"] = list(self.alpha_ci95_N_per_V)
        d["kind"] = "afmconfocal lateral calibration"
        return d

    def save(self, path: str | Path) -> Path:
        """Write the calibration JSON atomically."""
        return write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")


def load_calibration(path: str | Path) -> LateralCalibration:
    """Read a calibration JSON written by :meth:`LateralCalibration.save`.

    Raises
    ------
    ValueError
        When the file is not such a calibration (the message names the file).
    """
    try:
        d = json.loads(Path(path).read_text())
        return LateralCalibration(
            alpha_N_per_V=float(d["alpha_N_per_V"]),
            alpha_ci95_N_per_V=tuple(d["alpha_ci95_N_per_V"]), mu_ref=float(d["mu_ref"]),
            slope_V_per_N=float(d["slope_V_per_N"]), intercept_V=float(d["intercept_V"]),
            adhesion_N=float(d["adhesion_N"]), r_squared=float(d["r_squared"]),
            loads_N=tuple(d["loads_N"]), halfwidths_V=tuple(d["halfwidths_V"]),
            warnings=tuple(d.get("warnings", ())), sources=tuple(d.get("sources", ())))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not an afmconfocal lateral calibration ({exc})") from None


def loop_halfwidth(trace_V: np.ndarray, retrace_V: np.ndarray, *, trim: float = 0.15
                   ) -> float:
    """Friction-loop half-width ``mean((V_trace − V_retrace)/2)``, V.

    Parameters
    ----------
    trace_V, retrace_V : ndarray
        Lateral signal of the trace and of the retrace, V, both ordered along
        the scan (the retrace is reversed here to match positions when it runs
        backwards; pass them as recorded in time).
    trim : float
        Fraction of each sweep dropped at both ends (the static-friction
        turnarounds), 0 ≤ trim < 0.5.
    """
    t = np.asarray(trace_V, dtype=float)
    r = np.asarray(retrace_V, dtype=float)[::-1]
    n = min(len(t), len(r))
    if n < 3:
        raise ValueError(f"a friction loop needs at least 3 points per sweep, got {n}")
    t, r = t[:n], r[:n]
    lo, hi = int(trim * n), n - int(trim * n)
    w = 0.5 * (t[lo:hi] - r[lo:hi])
    w = w[np.isfinite(w)]
    if w.size == 0:
        raise ValueError("no finite lateral values in the loop")
    return float(np.mean(w))


def fit_lateral_calibration(loads_N: Sequence[float], halfwidths_V: Sequence[float], *,
                            mu: float = MU_GLASS, sources: Sequence[str] = ()
                            ) -> LateralCalibration:
    """Fit ``W_V = (μ/α)·L + c`` and return α with its 95 % interval.

    Warns (:class:`CalibrationWarning`, also recorded in ``warnings``) when a
    quadratic term is significant (F-test, p < 0.01) or R² < 0.98.

    Raises
    ------
    ValueError
        Fewer than 3 distinct loads, or a slope that is not positive.
    """
    from scipy import stats  # 1 s to import: only when a calibration is fitted

    L = np.asarray(loads_N, dtype=float)
    W = np.asarray(halfwidths_V, dtype=float)
    ok = np.isfinite(L) & np.isfinite(W)
    L, W = L[ok], W[ok]
    if len(np.unique(L)) < 3:
        raise ValueError(f"need friction loops at >= 3 different loads, got {len(np.unique(L))}")
    fit = stats.linregress(L, W)
    slope, intercept = float(fit.slope), float(fit.intercept)
    if not slope > 0:
        raise ValueError(f"half-width does not grow with load (slope {slope:.3g} V/N)")
    n = len(L)
    t = stats.t.ppf(0.975, n - 2) if n > 2 else np.inf
    se = float(fit.stderr)
    lo_s, hi_s = slope - t * se, slope + t * se
    ci = (mu / hi_s, mu / lo_s if lo_s > 0 else float("inf"))
    notes: list[str] = []
    r2 = float(fit.rvalue**2)
    if n >= 4:
        res1 = W - (slope * L + intercept)
        coef2 = np.polyfit(L, W, 2)
        res2 = W - np.polyval(coef2, L)
        ss1, ss2 = float(res1 @ res1), float(res2 @ res2)
        if ss2 > 0:
            f = (ss1 - ss2) / (ss2 / (n - 3))
            p = float(stats.f.sf(f, 1, n - 3))
            if p < 0.01:
                notes.append(f"half-width is not linear in load (quadratic term p = {p:.2g}); "
                             "α from the straight line may be biased")
    if r2 < 0.98:
        notes.append(f"poor straight-line fit (R² = {r2:.3f})")
    if lo_s <= 0:
        notes.append("slope not significantly positive: α is unbounded above")
    for note in notes:
        warnings.warn(note, CalibrationWarning, stacklevel=2)
    return LateralCalibration(
        alpha_N_per_V=mu / slope, alpha_ci95_N_per_V=(float(ci[0]), float(ci[1])), mu_ref=mu,
        slope_V_per_N=slope, intercept_V=intercept, adhesion_N=intercept / slope,
        r_squared=r2, loads_N=tuple(map(float, L)), halfwidths_V=tuple(map(float, W)),
        warnings=tuple(notes), sources=tuple(map(str, sources)))


def loops_from_curve(curve: Curve, *, load_from: str = "setpoint", trim: float = 0.15
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(loads_N, halfwidths_V) of the friction loops held as segments of ``curve``.

    A loop is a segment of style ``trace`` followed by one of style ``retrace``.
    ``load_from="setpoint"`` takes L = k·s·V_setpoint of the trace segment;
    ``"deflection"`` the mean measured vDeflection force during the loop.

    Raises
    ------
    ValueError
        No trace/retrace pair, or no load available.
    """
    loads, widths = [], []
    segs = curve.segments
    for a, b in zip(segs[:-1], segs[1:], strict=True):
        if (a.settings.style or "") != "trace" or (b.settings.style or "") != "retrace":
            continue
        widths.append(loop_halfwidth(a.channel("hDeflection", "volts"),
                                     b.channel("hDeflection", "volts"), trim=trim))
        if load_from == "setpoint":
            if a.settings.setpoint_N is None:
                raise ValueError(f"{curve.metadata.path}: segment {a.index} has no setpoint in N "
                                 "(spring constant or sensitivity missing?)")
            loads.append(a.settings.setpoint_N)
        elif load_from == "deflection":
            f = np.concatenate([a.channels["vDeflection"], b.channels["vDeflection"]])
            loads.append(float(np.nanmean(f)))
        else:
            raise ValueError(f"load_from must be 'setpoint' or 'deflection', not {load_from!r}")
    if not loads:
        raise ValueError(f"{curve.metadata.path}: no trace/retrace segment pair (friction loop)")
    return np.asarray(loads), np.asarray(widths)


def is_calibration_curve(curve: Curve) -> bool:
    """True when ``curve`` holds friction loops (trace followed by retrace segments)."""
    styles = [s.settings.style or "" for s in curve.segments]
    return any(a == "trace" and b == "retrace" for a, b in zip(styles[:-1], styles[1:],
                                                               strict=True))


def calibrate_from_files(paths: Sequence[str | Path], *, mu: float = MU_GLASS,
                         load_from: str = "setpoint", **load_options) -> LateralCalibration:
    """Calibrate from JPK files holding friction loops (all loops of all files pooled)."""
    loads, widths = [], []
    for path in paths:
        try:
            for curve in load(path, **load_options):
                L, W = loops_from_curve(curve, load_from=load_from)
                loads.append(L)
                widths.append(W)
        except LoaderError:
            raise
    return fit_lateral_calibration(np.concatenate(loads), np.concatenate(widths), mu=mu,
                                   sources=[str(p) for p in paths])


def calibrate_from_csv(path: str | Path, *, mu: float = MU_GLASS, trim: float = 0.15
                       ) -> LateralCalibration:
    """Calibrate from a CSV (``load_N,trace_V,retrace_V`` or ``load_N,halfwidth_V``).

    Raises
    ------
    ValueError
        Missing columns or non-numeric rows; the message names the file and row.
    """
    df = pd.read_csv(path, comment="#")
    cols = set(df.columns)
    if "load_N" not in cols:
        raise ValueError(f"{path}: no 'load_N' column (columns: {', '.join(df.columns)})")
    for c in df.columns:
        bad = pd.to_numeric(df[c], errors="coerce").isna() & df[c].notna()
        if bad.any():
            raise ValueError(f"{path}: row {int(np.flatnonzero(bad)[0]) + 2}: column {c!r} is "
                             "not a number")
    if "halfwidth_V" in cols:
        return fit_lateral_calibration(df["load_N"], df["halfwidth_V"], mu=mu,
                                       sources=[str(path)])
    if not {"trace_V", "retrace_V"} <= cols:
        raise ValueError(f"{path}: need columns trace_V and retrace_V, or halfwidth_V")
    loads, widths = [], []
    for load_N, g in df.groupby("load_N", sort=True):
        widths.append(loop_halfwidth(g["trace_V"].to_numpy(),
                                     g["retrace_V"].to_numpy()[::-1], trim=trim))
        loads.append(float(load_N))
    return fit_lateral_calibration(loads, widths, mu=mu, sources=[str(path)])
