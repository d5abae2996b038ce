"""What the fit compares with: analysed lateral tests, their fold outcome, the pull-off.

:func:`measurements_from_batch` turns a batch's results (:class:`BatchResult`) into
:class:`Measurements`: one :class:`LateralMeasurement` per analysed lateral test (F_L(x)
binned up to the peak, F_peak, x_peak, d/R, speed; the fold outcome and size at the peak
from the confocal stack of the same test when there is one) and one :class:`PullOff` (W_ad
of the normal curves). They are written as ``measurements.json``
(:data:`MEASUREMENTS_SCHEMA`), which the fit also reads in place of lab files (so a fold
outcome judged by eye can be entered by hand).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["LateralMeasurement", "PullOff", "Measurements", "measurements_from_batch",
           "load_measurements", "MEASUREMENTS_SCHEMA", "bin_curve", "pair_key", "peak_passed",
           "fold_at_peak"]

MEASUREMENTS_SCHEMA = "afmconfocal.fit-measurements/1"


@dataclass(frozen=True)
class LateralMeasurement:
    """One analysed lateral test (SI units).

    Attributes
    ----------
    name : str
        The file (and curve) it came from.
    d_over_R, v_m_per_s : float
        Indentation depth over radius and slide speed (the scene is made for these).
    x_m, force_N : tuple of float
        F_L(x) binned up to the peak (the whole record when the peak was not reached).
    sigma_N : tuple of float
        The measurement's noise of each binned point (point noise / √points in the bin).
    F_peak_N, x_peak_m : float
        Peak force and its travel (the record's maximum when ``peak_reached`` is False).
    noise_N : float
        Point-to-point noise of F_L.
    peak_reached : bool
        False: the record ends before the peak (F_peak and x_peak are lower bounds).
    fold : bool or None
        A fold at or before the peak in the confocal stack (None: no stack).
    fold_size_m : float or None
        Its size at the peak.
    stack : str or None
        The confocal stack the fold outcome came from.
    """

    name: str
    d_over_R: float
    v_m_per_s: float
    x_m: tuple[float, ...]
    force_N: tuple[float, ...]
    sigma_N: tuple[float, ...]
    F_peak_N: float
    x_peak_m: float
    noise_N: float
    peak_reached: bool = True
    fold: bool | None = None
    fold_size_m: float | None = None
    stack: str | None = None

    def __post_init__(self) -> None:
        n = len(self.x_m)
        if n < 2 or len(self.force_N) != n or len(self.sigma_N) != n:
            raise ValueError(f"{self.name}: x_m, force_N and sigma_N need one value each per "
                             f"point (at least 2), got {n}, {len(self.force_N)}, "
                             f"{len(self.sigma_N)}")
        if not (0 < self.d_over_R < 1 and self.v_m_per_s > 0):
            raise ValueError(f"{self.name}: needs 0 < d_over_R < 1 and v_m_per_s > 0, got "
                             f"{self.d_over_R}, {self.v_m_per_s}")


@dataclass(frozen=True)
class PullOff:
    """The adhesion energy of the pull-off analysis, J/m².

    ``reached`` False: no curve detached (W_ad is a lower bound)."""

    W_ad_J_m2: float
    reached: bool = True
    curves: int = 1
    spread_J_m2: float = 0.0


@dataclass(frozen=True)
class Measurements:
    """The lateral tests that share one interface, and its pull-off."""

    lateral: tuple[LateralMeasurement, ...]
    pull_off: PullOff | None = None
    radius_m: float | None = None
    source: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["schema"] = MEASUREMENTS_SCHEMA
        return d

    def save(self, path: str | Path) -> Path:
        from afmconfocal.util.atomic import write_text

        return write_text(Path(path), json.dumps(self.to_dict(), indent=1) + "\n")


def load_measurements(path: str | Path) -> Measurements:
    """Read ``measurements.json``.

    Raises
    ------
    ValueError
        Not JSON, another schema, or a bad entry (the message names the file and the entry).
    """
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    if not isinstance(d, dict) or d.get("schema") != MEASUREMENTS_SCHEMA:
        raise ValueError(f"{path}: not {MEASUREMENTS_SCHEMA} (schema "
                         f"{d.get('schema') if isinstance(d, dict) else None!r})")
    tests = []
    for i, t in enumerate(d.get("lateral") or []):
        try:
            tests.append(LateralMeasurement(**{**t, **{k: tuple(map(float, t[k])) for k in
                                                       ("x_m", "force_N", "sigma_N")}}))
        except (TypeError, KeyError, ValueError) as exc:
            raise ValueError(f"{path}: lateral[{i}]: {exc}") from None
    if not tests:
        raise ValueError(f"{path}: no lateral tests")
    po = d.get("pull_off")
    try:
        pull = PullOff(**po) if po else None
    except TypeError as exc:
        raise ValueError(f"{path}: pull_off: {exc}") from None
    return Measurements(tuple(tests), pull, d.get("radius_m"), d.get("source", str(path)),
                        tuple(d.get("notes", ())))


def bin_curve(x: np.ndarray, f: np.ndarray, noise: float, x_end: float, n: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F_L(x) for 0 ≤ x ≤ ``x_end`` in at most ``n`` bins of equal travel: bin centres,
    mean forces and the noise of each mean (``noise`` / √points)."""
    keep = (x >= 0) & (x <= x_end) & np.isfinite(f)
    x, f = x[keep], f[keep]
    if x.size < 2:
        raise ValueError("fewer than 2 points of F_L(x) before the peak")
    edges = np.linspace(0.0, x_end, min(n, x.size) + 1)
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
    cnt = np.bincount(idx, minlength=len(edges) - 1)
    sx = np.bincount(idx, x, minlength=len(edges) - 1)
    sf = np.bincount(idx, f, minlength=len(edges) - 1)
    ok = cnt > 0
    return sx[ok] / cnt[ok], sf[ok] / cnt[ok], noise / np.sqrt(cnt[ok])


def pair_key(path: str | Path) -> tuple[str, str]:
    """(folder, stem without a trailing ``_lateral`` / ``_confocal`` / ``_normal``): a
    lateral test and a confocal stack of the same experiment share it."""
    p = Path(path)
    stem = p.stem.removesuffix(".ome")
    head, _, tail = stem.rpartition("_")
    if head and tail in ("lateral", "confocal", "stack", "normal", "pulloff"):
        stem = head
    return str(p.parent), stem


def peak_passed(x: np.ndarray, f: np.ndarray, F_peak: float, x_peak: float, noise: float
                ) -> bool:
    """True when F_L falls, after x_peak, 10 % (and 5 noise) below F_peak: the record went
    past its peak (the analysis' ``ends_before_peak`` also fires on a record that stops
    within a few points of a steep drop, as a run stopped after the peak does)."""
    after = np.isfinite(f) & (x > x_peak)
    return bool(after.any() and np.min(f[after]) < min(0.9 * F_peak, F_peak - 5 * noise))


def fold_at_peak(frames, x_peak_m: float, v_m_per_s: float, tol_m: float = 0.0
                 ) -> tuple[bool | None, float | None]:
    """The fold outcome and size at the peak from a stack's per-frame table.

    The frames are taken to start at the start of the slide (as the virtual lab and the
    paper's recordings do): frame k is at travel ``v·(t_k − t_0)``. A fold in any frame up
    to ``x_peak + tol`` counts; its size is that of the last such frame with a fold.
    """
    if frames is None or not len(frames) or "fold_detected" not in frames:
        return None, None
    t = np.asarray(frames["t_s"], float)
    x = v_m_per_s * (t - t[0]) if np.isfinite(t).all() else np.arange(len(t)) * np.nan
    det = np.asarray(frames["fold_detected"], bool)
    upto = x <= x_peak_m + tol_m if np.isfinite(x).all() else np.ones(len(t), bool)
    hit = det & upto
    if not hit.any():
        return False, None
    size = np.asarray(frames["fold_size_m"], float)[np.flatnonzero(hit)[-1]]
    return True, float(size)


def measurements_from_batch(batch, *, max_points: int = 100, radius_m: float | None = None,
                            source: str = "") -> Measurements:
    """The fit's measurements from a batch (:class:`afmconfocal.workflow.batch.BatchResult`).

    Raises
    ------
    ValueError
        No lateral test was analysed (naming the failures when there were some).
    """
    table = batch.table
    ok = table.error.fillna("") == ""
    stacks = {pair_key(name): scan for name, scan in batch.stacks.items()}
    tests, notes = [], []
    for _, row in table[(table.kind == "lateral") & ok].iterrows():
        r = batch.lateral.get((row.file, row.curve))
        name = f"{Path(row.file).name}[{row.curve}]"
        if r is None or not np.isfinite(row.d_over_R if row.d_over_R is not None else np.nan):
            notes.append(f"{name}: left out (no d/R)")
            continue
        x = np.asarray(r.x_m, float)
        f = np.asarray(r.force_N, float)
        reached = peak_passed(x, f, float(r.F_peak_N), float(r.x_peak_m), float(r.noise_N))
        x_end = float(r.x_peak_m) if reached else float(np.nanmax(x))
        bx, bf, bs = bin_curve(x, f, float(r.noise_N), x_end, max_points)
        scan = stacks.get(pair_key(row.file))
        fold, size = fold_at_peak(getattr(scan, "frames", None), float(r.x_peak_m),
                                  float(r.speed_m_per_s))
        tests.append(LateralMeasurement(
            name=name, d_over_R=float(row.d_over_R), v_m_per_s=float(r.speed_m_per_s),
            x_m=tuple(bx), force_N=tuple(bf), sigma_N=tuple(bs), F_peak_N=float(r.F_peak_N),
            x_peak_m=float(r.x_peak_m), noise_N=float(r.noise_N), peak_reached=reached,
            fold=fold, fold_size_m=size,
            stack=None if scan is None else Path(scan.path).name))
    bad = table[(table.kind == "lateral") & ~ok]
    notes += [f"{Path(f).name}: {e}" for f, e in zip(bad.file, bad.error, strict=True)]
    if not tests:
        raise ValueError(f"{source or 'batch'}: no analysed lateral test to fit"
                         + (f" ({'; '.join(notes)})" if notes else ""))
    adh = table[(table.kind == "adhesion") & ok]
    W = adh["W_ad_J_m2"].astype(float)
    flags = adh["flags"].fillna("").astype(str)
    detached = W.notna() & ~flags.str.contains("pull_off_not_reached")
    pull = None
    if detached.any():
        w = W[detached]
        pull = PullOff(float(w.median()), True, int(detached.sum()),
                       float(w.max() - w.min()) / 2)
    elif W.notna().any():
        pull = PullOff(float(W.max()), False, int(W.notna().sum()))
    return Measurements(tuple(tests), pull, radius_m, source, tuple(notes))
