"""Virtual JPK lateral test of a fem run: approach, dwell, lateral translation, retract.

The lever records fem's experiment (the file's clock starts at the free approach):

* **extend**: the probe approaches from ``gap_m`` above the surface at fem's approach
  speed (no force), then follows fem's approach phase to the indentation depth;
* **pause**: fem's hold (the dwell);
* **lateral** (segment type ``lateral-translation``): fem's slide, with a stage channel
  ``stageX``; the probe lags the stage by F_L / k_lat (the lever in series), so the
  stage position is fem's travel + F_L / k_lat;
* **retract**: fem's retract phase when the scene has one; otherwise *not simulated*: an
  unloading ramp back to the start height with the forces scaled by
  (depth / depth at the end)^(3/2) (recorded in the truth as ``retract_model``).

Forces on the sphere are fem's line forces × 2R (:func:`~afmconfocal.virtual.result.line_to_total`).
Channels: ``vDeflection`` = F_n + k·s·(offset + drift·t) + thermal noise √(k_B T k);
``hDeflection`` (V) = lateral offset + drift·t + (F_L + thermal noise √(k_B T k_lat)) / α;
``height`` / ``measuredHeight``: base height = tip − F_n / k (JPK's tip = height + F/k),
the tip at ``surface_height_m`` − depth; all sampled at ``sampling_rate_Hz`` at the bin
centres JPK uses.
"""

from __future__ import annotations

import numpy as np

from afmconfocal.io.jpk.writer import WriterCurve, WriterSegment
from afmconfocal.virtual.instruments import LEVER, Lever
from afmconfocal.virtual.result import FemResult

__all__ = ["lateral_test", "file_clock_offset_s", "GAP_M", "SURFACE_HEIGHT_M"]

#: Free approach before contact, m.
GAP_M = 2.0e-6
#: Undeformed surface on the height axis, m.
SURFACE_HEIGHT_M = 30e-6


def file_clock_offset_s(result: FemResult, gap_m: float = GAP_M) -> float:
    """File time of fem's t = 0 (the free approach before it), s."""
    return gap_m / float(result.scene["loading"]["approach_speed"])


def _times(t0: float, t1: float, rate: float) -> tuple[np.ndarray, float]:
    """Bin-centre sample times of a segment from ``t0`` to ``t1`` (JPK: (i + ½)·D/n)."""
    dur = t1 - t0
    n = max(int(round(dur * rate)), 10)
    return t0 + (np.arange(n) + 0.5) * dur / n, dur


def lateral_test(result: FemResult, rng: np.random.Generator, lever: Lever = LEVER, *,
                 gap_m: float = GAP_M, surface_height_m: float = SURFACE_HEIGHT_M
                 ) -> tuple[WriterCurve, dict]:
    """The lateral-test curve of ``result`` and its truth.

    Returns
    -------
    curve : WriterCurve
        For :func:`afmconfocal.io.jpk.writer.write_jpk_force`.
    truth : dict
        fem's F_peak, x_peak, peak_reached, depth and d/R, the lever (with α), the clock
        offset, the segment times and the retract model (SI units).

    Raises
    ------
    ValueError
        The run has no slide phase.
    """
    ph = result.phases()
    if "slide" not in ph:
        raise ValueError(f"{result.path}: the run has no slide (phases: {', '.join(ph)})")
    v_app = float(result.scene["loading"]["approach_speed"])
    R = result.radius_m
    k, s, a = lever.spring_constant_N_per_m, lever.sensitivity_m_per_V, lever.lateral_factor_N_per_V
    off = file_clock_offset_s(result, gap_m)
    rate = lever.sampling_rate_Hz
    t_app1 = ph.get("approach", (0.0, 0.0))[1]
    bounds = {"extend": (-off, t_app1), "pause": ph.get("hold"), "lateral": ph["slide"]}
    segs: list[WriterSegment] = []
    seg_truth: dict[str, dict] = {}
    for kind, span in bounds.items():
        if span is None:
            continue
        t, dur = _times(span[0], span[1], rate)
        fl, fn = result.force_at(t)
        x, z = result.kinematics_at(t)
        free = t < 0
        z = np.where(free, v_app * t, z)  # above the surface before fem's t = 0
        fl, fn = np.where(free, 0.0, fl), np.where(free, 0.0, fn)
        segs.append(_segment(kind, t + off, dur, fl, fn, x, z, rng, lever, surface_height_m,
                             lateral=kind == "lateral"))
        seg_truth[kind] = {"t_file_start_s": span[0] + off, "duration_s": dur,
                           "points": len(t)}
    # retract: fem's, or an unloading ramp (not simulated)
    t_end = float(result.history["time_s"].iloc[-1])
    if "retract" in ph:
        t, dur = _times(*ph["retract"], rate)
        fl, fn = result.force_at(t)
        x, z = result.kinematics_at(t)
        model = "fem retract phase"
        tr = t
    else:
        fl_end, fn_end = (float(v[0]) for v in result.force_at(np.array([t_end])))
        x_end, z_end = (float(v[0]) for v in result.kinematics_at(np.array([t_end])))
        dur = (z_end + gap_m) / v_app
        tr, _ = _times(t_end, t_end + dur, rate)
        z = z_end - v_app * (tr - t_end)
        scale = (np.clip(z, 0, None) / z_end) ** 1.5 if z_end > 0 else np.zeros_like(z)
        fl, fn, x = fl_end * scale, fn_end * scale, np.full_like(z, x_end)
        model = ("not simulated: unloading ramp at the approach speed, forces scaled by "
                 "(depth/depth_end)^1.5")
    segs.append(_segment("retract", tr + off, dur, fl, fn, x, z, rng, lever, surface_height_m))
    seg_truth["retract"] = {"t_file_start_s": float(tr[0] - 0.5 * dur / len(tr) + off),
                            "duration_s": dur, "points": len(tr), "model": model}
    depth_end = float(result.kinematics_at(np.array([t_app1]))[1][0])
    sm = result.summary
    truth = {
        "kind": "virtual lateral test", "result": result.name,
        "F_peak_N": sm.get("F_peak_N"), "x_peak_m": sm.get("x_peak_m"),
        "peak_reached": result.peak_reached, "radius_m": R, "depth_m": depth_end,
        "d_over_R": depth_end / R, "v_m_per_s": float(result.scene["loading"]["slide_speed"]),
        "slide_travel_m": float(result.history["x_m"].iloc[-1]),
        "fold_detected": sm.get("fold_detected"), "fold_size_max_m": sm.get("fold_size_max_m"),
        "fold_size_at_peak_m": sm.get("fold_size_at_peak_m"),
        "W_ad_J_m2": result.W_ad_J_m2,
        "force_conversion": "F = line force x 2R (fem.post.output; the paper's 2D -> 3D)",
        "fem_time_zero_file_s": off, "segments": seg_truth,
        "lever": {"spring_constant_N_per_m": k, "sensitivity_m_per_V": s,
                  "alpha_N_per_V": a, "lateral_stiffness_N_per_m": lever.lateral_stiffness_N_per_m,
                  "thermal_force_N": lever.thermal_force_N,
                  "thermal_lateral_force_N": lever.thermal_lateral_force_N,
                  "drift_V_per_s": lever.drift_V_per_s, "sampling_rate_Hz": rate},
        "surface_height_m": surface_height_m, "gap_m": gap_m,
    }
    return WriterCurve(segs, spring_constant=k, sensitivity=s), truth


def _segment(kind: str, t_file: np.ndarray, dur: float, fl: np.ndarray, fn: np.ndarray,
             x: np.ndarray, z: np.ndarray, rng: np.random.Generator, lever: Lever,
             surface: float, lateral: bool = False) -> WriterSegment:
    k, s, a = lever.spring_constant_N_per_m, lever.sensitivity_m_per_V, lever.lateral_factor_N_per_V
    n = len(t_file)
    drift = lever.drift_V_per_s * t_file
    v_def = fn + k * s * (lever.offset_V + drift) + lever.thermal_force_N * rng.standard_normal(n)
    h_def = (lever.lateral_offset_V + drift
             + (fl + lever.thermal_lateral_force_N * rng.standard_normal(n)) / a)
    base = surface - z - fn / k  # JPK: tip = height + F/k
    ch = {"vDeflection": v_def, "height": base,
          "measuredHeight": base + lever.height_noise_m * rng.standard_normal(n),
          "hDeflection": h_def}
    extra: dict = {}
    if lateral:
        ch["stageX"] = (x + fl / lever.lateral_stiffness_N_per_m
                        + lever.stage_noise_m * rng.standard_normal(n))
        extra = {"segment_type": "lateral-translation", "x_start": float(x[0]),
                 "x_end": float(x[-1])}
    elif kind == "pause":
        extra = {"segment_type": "constant-height-pause"}
    z_span = float(np.ptp(base)) if kind in ("extend", "retract") else 0.0
    if kind == "extend":
        extra.update(z_start=z_span, z_end=0.0, setpoint_V=float(fn[-1] / (k * s)))
    elif kind == "retract":
        extra.update(z_start=0.0, z_end=z_span)
    return WriterSegment(kind, dur, ch, baseline_V=lever.offset_V, **extra)
