"""Lateral tests: the stage drags the substrate under the indented probe.

A lateral test file holds an indent (``extend``), a dwell (``pause``, 15–20 s),
the lateral translation (a segment of style ``lateral``, kind ``other``) and a
retract. The lateral signal ``hDeflection`` (V) becomes the lateral force with
the calibration α (N/V): ``F_L = α·(V − V_baseline)``, the baseline being the
lateral signal at rest at the end of the dwell. The stage position is a
recorded channel when present (``stageX``, ``xPosition`` or
``capacitiveSensorXPosition``, in m), otherwise speed × time, the speed from
the segment's planned move or given by the user.

From F_L(x) the analysis gives the initial lateral stiffness, F_peak and its
position, the drops after it (precipitous drops, as when a fold releases at
the trailing edge), the plateau level and spread, and stick-slip events.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.signal import find_peaks

from afmconfocal.io.records import Curve, Segment
from afmconfocal.util.robust import robust_std

__all__ = ["LateralResult", "LateralRecord", "Drop", "analyse_lateral", "analyse_lateral_arrays",
           "is_lateral_curve", "lateral_record", "lateral_segment", "STAGE_CHANNELS"]

#: Stage-position channel names, in order of preference (m).
STAGE_CHANNELS = ("stageX", "xPosition", "capacitiveSensorXPosition")


@dataclass(frozen=True)
class Drop:
    """One force drop: from a local maximum to the next local minimum."""

    x_start_m: float
    x_end_m: float
    force_before_N: float
    force_after_N: float

    @property
    def size_N(self) -> float:
        return self.force_before_N - self.force_after_N


@dataclass(frozen=True)
class LateralResult:
    """The numbers of one lateral test (SI units).

    Attributes
    ----------
    x_m, force_N : ndarray
        Lateral displacement of the stage from the start of the move, m, and F_L, N.
    baseline_V : float
        Lateral signal at rest (end of the dwell), V.
    noise_N : float
        Point-to-point noise of F_L (robust estimate), N.
    stiffness_N_per_m : float
        Initial lateral stiffness dF_L/dx (line over 5–30 % of F_peak before the peak).
    F_peak_N, x_peak_m : float
        Peak lateral force and its displacement.
    drops : tuple of Drop
        Drops after the peak larger than the detection threshold.
    precipitous_drops : tuple of Drop
        The drops that are steep (fall within 2 % of the travel) and large (≥ 10 %
        of F_peak), as when a fold releases.
    plateau_N, plateau_spread_N : float
        Median and robust spread of F_L after the peak (after the first precipitous
        drop when there is one); NaN when the record ends before.
    stick_slip_events : int
        Number of drops in the plateau region above the threshold.
    stick_slip_mean_N : float
        Their mean size (NaN when none).
    speed_m_per_s : float or None
        Stage speed used or measured.
    depth_m : float or None
        Indentation depth at the end of the indent, when the approach allows it.
    flags : tuple of str
        ``ends_before_peak``, ``nan_removed``, ``no_dwell``, ``x_from_speed``…
    """

    x_m: np.ndarray
    force_N: np.ndarray
    baseline_V: float
    noise_N: float
    stiffness_N_per_m: float
    F_peak_N: float
    x_peak_m: float
    drops: tuple[Drop, ...]
    precipitous_drops: tuple[Drop, ...]
    plateau_N: float
    plateau_spread_N: float
    stick_slip_events: int
    stick_slip_mean_N: float
    speed_m_per_s: float | None = None
    depth_m: float | None = None
    flags: tuple[str, ...] = field(default_factory=tuple)

    def as_row(self) -> dict[str, object]:
        """A CSV row (units in the keys)."""
        return {"F_peak_N": self.F_peak_N, "x_peak_m": self.x_peak_m,
                "plateau_N": self.plateau_N, "plateau_spread_N": self.plateau_spread_N,
                "stiffness_N_per_m": self.stiffness_N_per_m,
                "n_precipitous_drops": len(self.precipitous_drops),
                "first_drop_N": (self.precipitous_drops[0].size_N if self.precipitous_drops
                                 else float("nan")),
                "stick_slip_events": self.stick_slip_events, "v_m_per_s": self.speed_m_per_s,
                "depth_m": self.depth_m, "flags": ";".join(self.flags)}


def _moving_average(y: np.ndarray, w: int) -> np.ndarray:
    if w <= 1 or len(y) < w:
        return y.copy()
    c = np.cumsum(np.concatenate([[0.0], y]))
    core = (c[w:] - c[:-w]) / w
    pad = w // 2
    return np.concatenate([np.full(pad, core[0]), core, np.full(len(y) - len(core) - pad,
                                                                  core[-1])])


def _noise(y: np.ndarray) -> float:
    d = np.diff(y)
    if d.size == 0:
        return 0.0
    return robust_std(d) / float(np.sqrt(2))


def _peak(x: np.ndarray, f: np.ndarray, fs: np.ndarray, noise: float) -> tuple[float, float]:
    """Peak by a local quadratic fit to the raw data around the smoothed maximum,
    stopping at a cliff on either side."""
    i = int(np.argmax(fs))
    level = fs[i] - max(4 * noise, 0.02 * abs(fs[i]))
    lo = i
    while lo > 0 and fs[lo - 1] >= level:
        lo -= 1
    hi = i
    while hi < len(fs) - 1 and fs[hi + 1] >= level:
        hi += 1
    if hi - lo < 4:
        return float(fs[i]), float(x[i])
    xs, ys = x[lo:hi + 1], f[lo:hi + 1]
    x0 = xs.mean()
    c2, c1, c0 = np.polyfit(xs - x0, ys, 2)
    if c2 < 0:
        xv = -c1 / (2 * c2)
        if xs[0] - x0 <= xv <= xs[-1] - x0:
            return float(c0 - c1**2 / (4 * c2)), float(xv + x0)
    fit = np.polyval([c2, c1, c0], xs - x0)
    j = int(np.argmax(fit))
    return float(fit[j]), float(xs[j])


def analyse_lateral_arrays(x_m: np.ndarray, force_N: np.ndarray, *, baseline_V: float = 0.0,
                           speed_m_per_s: float | None = None, depth_m: float | None = None,
                           flags: tuple[str, ...] = ()) -> LateralResult:
    """Analyse F_L(x) given as arrays (x in m, F_L in N, baseline already removed).

    Raises
    ------
    ValueError
        Fewer than 10 finite points.
    """
    x = np.asarray(x_m, dtype=float)
    f = np.asarray(force_N, dtype=float)
    flags = list(flags)
    ok = np.isfinite(x) & np.isfinite(f)
    if not ok.all():
        flags.append("nan_removed")
        x, f = x[ok], f[ok]
    if len(f) < 10:
        raise ValueError(f"lateral record has {len(f)} finite points; need at least 10")
    n = len(f)
    noise = _noise(f)
    w = max(5, (n // 200) | 1)
    fs = _moving_average(f, w)
    F_peak, x_peak = _peak(x, f, fs, noise / np.sqrt(w))
    i_peak = int(np.argmax(fs))
    travel = float(x[-1] - x[0]) if n > 1 else 0.0
    # the record ends at its maximum, or the maximum lies in its last 2 % with no clear fall
    # after it (a record that ends 10 % of F_peak and 5 noise sigma below its maximum shows
    # the peak, however short the fall; raw, since a fall shorter than the smoothing window
    # barely moves the average)
    fell = bool(f[-1] < fs[i_peak] - max(5 * noise, 0.1 * abs(fs[i_peak])))
    if ((i_peak >= n - max(3, n // 50) and not fell)
            or fs[-1] >= fs[i_peak] - 3 * noise / np.sqrt(w)):
        flags.append("ends_before_peak")
    # initial stiffness: line over 5-30 % of the peak before it
    rise = np.flatnonzero((fs[:i_peak + 1] >= 0.05 * F_peak) & (fs[:i_peak + 1] <= 0.3 * F_peak))
    stiffness = float(np.polyfit(x[rise], f[rise], 1)[0]) if rise.size >= 3 else float("nan")
    # drops after the peak: local maxima with enough prominence, each to the next minimum
    thr = max(5 * noise / np.sqrt(w), 0.01 * abs(F_peak))
    drops: list[Drop] = []
    post = fs[i_peak:]
    xp = x[i_peak:]
    maxima, _ = find_peaks(np.concatenate([[-np.inf], post]), prominence=thr)
    maxima = maxima - 1
    minima, _ = find_peaks(-post, prominence=thr)
    for m in maxima:
        later = minima[minima > m]
        if later.size == 0:
            continue
        k = int(later[0])
        if post[m] - post[k] >= thr:
            # one-sided means of the raw data, so the cliff does not smear the levels
            a, b = i_peak + int(m), i_peak + k
            before = float(np.mean(f[max(0, a - w // 2):a + 1]))
            after = float(np.mean(f[b:b + w // 2 + 1]))
            drops.append(Drop(float(xp[m]), float(xp[k]), before, after))
    steep = tuple(d for d in drops if d.size_N >= 0.1 * F_peak
                  and (d.x_end_m - d.x_start_m) <= 0.02 * max(travel, 1e-30))
    start = i_peak + 1
    if steep:
        start = int(np.searchsorted(x, steep[0].x_end_m))
    plateau_region = f[start:]
    if "ends_before_peak" in flags or plateau_region.size < 5:
        plateau = spread = float("nan")
        events: list[Drop] = []
    else:
        plateau = float(np.median(plateau_region))
        q75, q25 = np.percentile(plateau_region, [75, 25])
        spread = float((q75 - q25) / 1.349)
        x_from = float(x[start])
        events = [d for d in drops if d.x_start_m >= x_from]
    return LateralResult(
        x_m=x, force_N=f, baseline_V=float(baseline_V), noise_N=noise,
        stiffness_N_per_m=stiffness, F_peak_N=F_peak, x_peak_m=x_peak, drops=tuple(drops),
        precipitous_drops=steep, plateau_N=plateau, plateau_spread_N=spread,
        stick_slip_events=len(events),
        stick_slip_mean_N=float(np.mean([d.size_N for d in events])) if events else float("nan"),
        speed_m_per_s=speed_m_per_s, depth_m=depth_m, flags=tuple(flags))


def lateral_segment(curve: Curve) -> Segment | None:
    """The lateral-translation segment: style ``lateral`` (or the first ``other`` segment
    with hDeflection after a pause)."""
    for s in curve.segments:
        if (s.settings.style or "") == "lateral":
            return s
    for i, s in enumerate(curve.segments):
        if s.kind == "other" and i > 0 and curve.segments[i - 1].kind == "pause" \
                and "hDeflection" in s.channel_names:
            return s
    return None


def is_lateral_curve(curve: Curve) -> bool:
    """True when ``curve`` is a lateral test (it has a lateral-translation segment)."""
    return lateral_segment(curve) is not None


def _depth(curve: Curve) -> float | None:
    """Indentation at the end of the indent: tip travel after the contact point, m.

    The baseline and contact point are the adhesion analysis's (:func:`approach_contact`),
    refined back to the last zero crossing of the corrected force.
    """
    from afmconfocal.adhesion.contact import HEIGHT_PRIORITY, approach_contact, tip_position

    ext = next((s for s in curve.segments if s.kind == "extend"), None)
    k = curve.spring_constant
    if ext is None or k is None:
        return None
    name = next((c for c in HEIGHT_PRIORITY if c in ext.channel_names), None)
    if name is None:
        return None
    h = ext.channels[name]
    f = ext.channels["vDeflection"]
    ok = np.isfinite(h) & np.isfinite(f)
    h, f = h[ok], f[ok]
    if len(f) < 20:
        return None
    ac = approach_contact(h, f)
    if ac.index is None:
        return None
    # a gradual (Hertz-like) onset leaves the band after the contact: walk back from the band
    # exit to where the corrected force last crossed zero
    j = int(ac.index)
    while j > 0 and ac.force_N[j - 1] > 0:
        j -= 1
    tip = tip_position(h, ac.force_N, k)
    return float(tip[j] - tip[-1])


@dataclass(frozen=True)
class LateralRecord:
    """What a lateral test recorded, before the lateral calibration (SI units and volts).

    :func:`lateral_record` reads it from a curve; :meth:`analyse` applies a calibration factor.
    The batch reads every file once into these records and calibrates them after the friction
    loops of all files are pooled.

    Attributes
    ----------
    x_m : ndarray
        Lateral displacement of the stage from the start of the move, m.
    signal_V : ndarray
        Lateral deflection minus its baseline, V.
    baseline_V : float
        Lateral signal at rest (end of the dwell), V.
    speed_m_per_s : float or None
        Stage speed used or measured.
    depth_m : float or None
        Indentation depth at the end of the indent, when the approach allows it.
    flags : tuple of str
        Notes on how the record was read (``no_dwell``, ``x_from_speed``).
    """

    x_m: np.ndarray
    signal_V: np.ndarray
    baseline_V: float
    speed_m_per_s: float | None
    depth_m: float | None
    flags: tuple[str, ...] = ()

    def analyse(self, alpha_N_per_V: float) -> LateralResult:
        """F_L = α · signal, analysed by :func:`analyse_lateral_arrays`."""
        return analyse_lateral_arrays(self.x_m, alpha_N_per_V * self.signal_V,
                                      baseline_V=self.baseline_V,
                                      speed_m_per_s=self.speed_m_per_s, depth_m=self.depth_m,
                                      flags=self.flags)


def lateral_record(curve: Curve, *, speed_m_per_s: float | None = None) -> LateralRecord:
    """Read the lateral move of a lateral-test curve (no calibration needed).

    Parameters
    ----------
    curve : Curve
        From :func:`afmconfocal.load`: indent, dwell, lateral move, retract.
    speed_m_per_s : float, optional
        Stage speed; overrides the segment's planned move. Needed when the file
        has neither a stage channel nor a planned move.

    Raises
    ------
    ValueError
        No lateral segment, no hDeflection, or no way to know the displacement.
    """
    seg = lateral_segment(curve)
    path = curve.metadata.path
    if seg is None:
        raise ValueError(f"{path}: no lateral-translation segment")
    if "hDeflection" not in seg.channel_names:
        raise ValueError(f"{path}: lateral segment {seg.index} has no hDeflection channel")
    flags: list[str] = []
    v = seg.channel("hDeflection", "volts")
    dwell = curve.segments[seg.index - 1] if seg.index > 0 else None
    if dwell is not None and dwell.kind == "pause" and "hDeflection" in dwell.channel_names:
        rest = dwell.channel("hDeflection", "volts")
        baseline = float(np.nanmedian(rest[-max(5, len(rest) // 5):]))
    else:
        flags.append("no_dwell")
        baseline = float(np.nanmedian(v[: max(5, len(v) // 50)]))
    stage = next((c for c in STAGE_CHANNELS if c in seg.channel_names), None)
    speed = speed_m_per_s
    if stage is not None and speed_m_per_s is None:
        xs = seg.channels[stage]
        x = np.abs(xs - xs[0])
        if seg.settings.duration:
            speed = float(abs(xs[-1] - xs[0]) / seg.settings.duration)
    else:
        speed = speed if speed is not None else seg.settings.lateral_speed
        if speed is None:
            raise ValueError(f"{path}: no stage channel ({', '.join(STAGE_CHANNELS)}) and no "
                             "planned lateral move; give the stage speed (--lateral-speed)")
        t = seg.time
        x = speed * (t - t[0])
        flags.append("x_from_speed")
    return LateralRecord(x, v - baseline, baseline, speed, _depth(curve), tuple(flags))


def analyse_lateral(curve: Curve, *, alpha_N_per_V: float,
                    speed_m_per_s: float | None = None) -> LateralResult:
    """Analyse one lateral-test curve: :func:`lateral_record`, then :meth:`LateralRecord.analyse`.

    Parameters
    ----------
    curve : Curve
        From :func:`afmconfocal.load`: indent, dwell, lateral move, retract.
    alpha_N_per_V : float
        Lateral calibration factor, N/V (see :mod:`afmconfocal.lateral.calibration`).
    speed_m_per_s : float, optional
        Stage speed; overrides the segment's planned move. Needed when the file
        has neither a stage channel nor a planned move.

    Raises
    ------
    ValueError
        No lateral segment, no hDeflection, or no way to know the displacement.
    """
    return lateral_record(curve, speed_m_per_s=speed_m_per_s).analyse(alpha_N_per_V)
