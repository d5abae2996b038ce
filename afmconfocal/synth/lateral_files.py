"""Synthetic friction-loop calibrations and lateral tests, as real ``.jpk-force`` files.

* ``calibration_loops_*.jpk-force``: a glass sphere on glass (μ = 0.4 by
  assumption): an approach, then a trace/retrace friction loop at each of
  several setpoints, then a retract. The loop half-width is
  ``μ·(L + F_adh)/α`` volts (Amontons with adhesion) plus noise, the sweep
  ends stick (the static-friction turnaround).
* ``lateral_<fold|nofold>_dR<d/R>_v<v>.jpk-force``: indent to d/R, dwell,
  drag at v, retract. The lateral force follows the signatures of the paper's
  Fig. 2c: non-folding — a rise to F_peak and a plateau just below it with minor
  stick-slip; folding — a small dip when the fold forms, a higher F_peak, a
  precipitous drop when the fold releases, then further fold cycles.

Each file has a ``.truth.json`` beside it (α, μ, F_adh, loads; or F_peak,
x_peak, plateau, drop positions, d/R, v). Forces in N, lengths in m.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from afmconfocal.io.jpk.writer import WriterCurve, WriterSegment, write_jpk_force
from afmconfocal.synth.jpk_files import _hertz_force
from afmconfocal.util.atomic import write_text

__all__ = ["calibration_curve", "lateral_curve", "lateral_force_model", "generate",
           "generate_set", "LATERAL_DEFAULTS"]

#: The probe and lever of the synthetic lateral tests (the paper's: R = 8.5 µm, k ≈ 40 N/m).
LATERAL_DEFAULTS = {
    "radius_m": 8.5e-6,
    "spring_constant_N_per_m": 40.0,
    "sensitivity_m_per_V": 5.0e-8,
    "alpha_N_per_V": 2.0e-6,
    "youngs_modulus_Pa": 5.67e3,
    "slide_distance_m": 30e-6,
    "dwell_s": 17.0,
    "noise_fraction": 0.005,
}


def _write(path: Path, curve: WriterCurve, truth: dict) -> list[Path]:
    out = write_jpk_force(path, curve)
    side = write_text(path.with_name(path.name + ".truth.json"),
                      json.dumps(truth, indent=1, sort_keys=True) + "\n")
    return [out, side]


def calibration_curve(rng: np.random.Generator, *, alpha_N_per_V: float = 2.0e-6,
                      mu: float = 0.4, adhesion_N: float = 5e-9,
                      loads_N: tuple[float, ...] = (20e-9, 50e-9, 100e-9, 150e-9, 200e-9),
                      k: float = 40.0, s: float = 5e-8, noise_V: float = 2e-4,
                      points: int = 200, scan_m: float = 5e-6, scan_time_s: float = 1.0
                      ) -> tuple[WriterCurve, dict]:
    """Friction loops at several loads on a reference pair, and their truth."""
    n_approach = 100
    h0 = 40e-6
    approach = {"vDeflection": np.linspace(0, loads_N[0], n_approach)
                + 1e-11 * rng.standard_normal(n_approach),
                "height": np.linspace(h0 + 2e-6, h0, n_approach),
                "hDeflection": noise_V * rng.standard_normal(n_approach)}
    segments = [WriterSegment("extend", 1.0, approach, setpoint_V=loads_N[0] / (k * s),
                              baseline_V=0.0)]
    offset_V = 0.05  # topography/crosstalk offset, cancels in the half-width
    x = np.linspace(0, 1, points)
    stick = np.clip(x / 0.08, 0, 1)  # static-friction turnaround at the start of a sweep
    widths = []
    for L in loads_N:
        w = mu * (L + adhesion_N) / alpha_N_per_V
        widths.append(w)
        for style, sign in (("trace", 1.0), ("retrace", -1.0)):
            v = offset_V + sign * w * (2 * stick - 1) * 1.0
            v = np.where(stick < 1, offset_V + sign * w * (2 * stick - 1), offset_V + sign * w)
            ch = {"vDeflection": np.full(points, L) + 2e-11 * rng.standard_normal(points),
                  "height": np.full(points, h0) + 1e-10 * rng.standard_normal(points),
                  "hDeflection": v + noise_V * rng.standard_normal(points)}
            segments.append(WriterSegment(style, scan_time_s, ch, setpoint_V=L / (k * s),
                                          baseline_V=0.0, segment_type=f"friction-{style}",
                                          x_start=0.0 if sign > 0 else scan_m,
                                          x_end=scan_m if sign > 0 else 0.0))
    retract = {key: v[::-1].copy() for key, v in approach.items()}
    segments.append(WriterSegment("retract", 1.0, retract, baseline_V=0.0))
    truth = {"kind": "calibration", "alpha_N_per_V": alpha_N_per_V, "mu_ref": mu,
             "adhesion_N": adhesion_N, "loads_N": list(loads_N), "halfwidths_V": widths,
             "slope_V_per_N": mu / alpha_N_per_V, "noise_V": noise_V,
             "spring_constant_N_per_m": k, "sensitivity_m_per_V": s}
    return WriterCurve(segments, spring_constant=k, sensitivity=s), truth


def lateral_force_model(x_m: np.ndarray, *, F_peak_N: float, x_peak_m: float, folding: bool,
                        rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """F_L(x) with the Fig. 2c signatures; returns the force and its features."""
    u = np.asarray(x_m) / x_peak_m
    rise = u * np.exp(1 - u)
    f = np.empty_like(u)
    left = u <= 1
    feats: dict = {"F_peak_N": F_peak_N, "x_peak_m": x_peak_m}
    if not folding:
        r, tau, amp, period = 0.9, 0.3, 0.02, 0.12
        decay = np.exp(-((u - 1) / tau) ** 2)
        phase = ((u - 1) / period) % 1.0
        saw = amp * (phase - 0.5) * (1 - decay)
        f[left] = rise[left]
        f[~left] = r + (1 - r) * decay[~left] + saw[~left]
        feats.update({"plateau_N": r * F_peak_N, "stick_slip_amplitude_N": amp * F_peak_N,
                      "stick_slip_period_m": period * x_peak_m, "drops_x_m": []})
    else:
        u_f, dip = 0.55, 0.04
        f[left] = rise[left] - dip * np.exp(-((u[left] - u_f) / 0.04) ** 2) * (u[left] < 0.9)
        r_f, top, period, cliff = 0.45, 0.85, 0.5, 0.01
        v = u[~left] - 1
        g = np.where(v < cliff, 1 - (1 - r_f) * v / cliff, 0.0)
        phase = ((v - cliff) % period) / period
        cyc = np.where(phase < 1 - cliff / period,
                       r_f + (top - r_f) * (phase / (1 - cliff / period)) ** 0.7,
                       top - (top - r_f) * (phase - (1 - cliff / period)) / (cliff / period))
        f[~left] = np.where(v < cliff, g, cyc)
        n_cyc = int(np.floor((u.max() - 1 - cliff) / period)) + 1
        drops = [x_peak_m * (1 + cliff / 2)] + [
            x_peak_m * (1 + cliff + (j + 1) * period - cliff / 2) for j in range(n_cyc)
            if 1 + cliff + (j + 1) * period <= u.max()]
        feats.update({"fold_dip_x_m": u_f * x_peak_m, "first_drop_N": (1 - r_f) * F_peak_N,
                      "after_drop_N": r_f * F_peak_N, "drops_x_m": drops,
                      "fold_cycle_m": period * x_peak_m})
    return F_peak_N * f, feats


def lateral_curve(rng: np.random.Generator, *, d_over_R: float, v_m_per_s: float,
                  folding: bool, stage_channel: bool = True, points: int = 1500,
                  **overrides) -> tuple[WriterCurve, dict]:
    """A lateral test (indent, dwell, drag, retract) and its truth."""
    p = dict(LATERAL_DEFAULTS, **overrides)
    R, k, s, alpha = (p["radius_m"], p["spring_constant_N_per_m"], p["sensitivity_m_per_V"],
                      p["alpha_N_per_V"])
    d = d_over_R * R
    # peak force grows with d/R and v (Fig. 2d); folding cases are higher
    F_peak = 40e-9 * (d_over_R / 0.4) ** 0.8 * (v_m_per_s / 1e-6) ** 0.08 * (1.6 if folding
                                                                               else 1.0)
    x_peak = (0.25 + 0.5 * d_over_R) * R
    noise_N = p["noise_fraction"] * F_peak
    noise_lat_V = noise_N / alpha  # the lateral channel's noise, in every segment
    e_star = p["youngs_modulus_Pa"] / 0.75
    contact = 45e-6
    n_in = 400
    h_in = np.linspace(contact + 2e-6, contact - d, n_in)
    # displacement-controlled indent: the tip goes to the contact minus d (stiff lever)
    f_in = _hertz_force(h_in, contact, k, R, e_star)
    f_end = float(f_in[-1])
    noise_v = 1e-11
    approach = {"vDeflection": f_in + noise_v * rng.standard_normal(n_in),
                "height": h_in, "measuredHeight": h_in + 1e-10 * rng.standard_normal(n_in),
                "hDeflection": noise_lat_V * rng.standard_normal(n_in)}
    dwell_n = 200
    baseline_V = 0.02
    dwell = {"vDeflection": np.full(dwell_n, f_end) + noise_v * rng.standard_normal(dwell_n),
             "height": np.full(dwell_n, h_in[-1]),
             "measuredHeight": np.full(dwell_n, h_in[-1]) + 1e-10 * rng.standard_normal(dwell_n),
             "hDeflection": baseline_V + noise_lat_V * rng.standard_normal(dwell_n)}
    distance = p["slide_distance_m"]
    x = np.linspace(0, distance, points)
    F_L, feats = lateral_force_model(x, F_peak_N=F_peak, x_peak_m=x_peak, folding=folding,
                                     rng=rng)
    lateral = {"vDeflection": np.full(points, f_end) + noise_v * rng.standard_normal(points),
               "height": np.full(points, h_in[-1]),
               "measuredHeight": np.full(points, h_in[-1]) + 1e-10 * rng.standard_normal(points),
               "hDeflection": baseline_V + (F_L + noise_N * rng.standard_normal(points)) / alpha}
    if stage_channel:
        lateral["stageX"] = x + 2e-9 * rng.standard_normal(points)
    duration = distance / v_m_per_s
    retract = {key: val[::-1].copy() for key, val in approach.items()}
    segs = [WriterSegment("extend", (2e-6 + d) / 1e-6, approach, z_start=2e-6 + d, z_end=0.0),
            WriterSegment("pause", p["dwell_s"], dwell, segment_type="constant-height-pause"),
            WriterSegment("lateral", duration, lateral, segment_type="lateral-translation",
                          x_start=0.0, x_end=distance),
            WriterSegment("retract", (2e-6 + d) / 1e-6, retract, z_start=0.0, z_end=2e-6 + d)]
    truth = {"kind": "lateral", "folding": folding, "d_over_R": d_over_R, "depth_m": d,
             "v_m_per_s": v_m_per_s, "radius_m": R, "alpha_N_per_V": alpha,
             "baseline_V": baseline_V, "noise_N": noise_N, "slide_distance_m": distance,
             "stage_channel": stage_channel, "spring_constant_N_per_m": k,
             "sensitivity_m_per_V": s, **feats}
    return WriterCurve(segs, spring_constant=k, sensitivity=s), truth


def generate_set(out_dir: Path, seed: int = 0, *, speeds=(0.1e-6, 1e-6, 10e-6),
                 ratios=(0.03, 0.1, 0.4, 0.9), points: int = 1500) -> list[Path]:
    """Write calibration loops and lateral tests over d/R × v × {fold, no fold}."""
    out_dir = Path(out_dir)
    rng = np.random.default_rng(seed)
    written: list[Path] = []
    c, t = calibration_curve(rng)
    written += _write(out_dir / "calibration_loops_glass.jpk-force", c, t)
    for folding in (False, True):
        for dr in ratios:
            for v in speeds:
                c, t = lateral_curve(rng, d_over_R=dr, v_m_per_s=v, folding=folding,
                                     stage_channel=(round(v * 1e7) % 2 == 0), points=points)
                name = (f"lateral_{'fold' if folding else 'nofold'}_dR{dr:g}_"
                        f"v{v * 1e6:g}um_s.jpk-force")
                written += _write(out_dir / name, c, t)
    return written


def generate(out_dir: Path, seed: int = 0) -> list[Path]:
    """The small sample set: calibration loops, and fold / no-fold tests at d/R = 0.4
    for v = 0.1, 1, 10 µm/s and at d/R = 0.1 for v = 1 µm/s."""
    out_dir = Path(out_dir)
    written = generate_set(out_dir, seed, speeds=(0.1e-6, 1e-6, 10e-6), ratios=(0.4,),
                           points=1200)
    rng = np.random.default_rng(seed + 1)
    for folding in (False, True):
        c, t = lateral_curve(rng, d_over_R=0.1, v_m_per_s=1e-6, folding=folding,
                             stage_channel=False, points=1200)
        written += _write(out_dir / f"lateral_{'fold' if folding else 'nofold'}_dR0.1_v1um_s"
                          ".jpk-force", c, t)
    # the probe of these files, for `afmconfocal batch` (radius_m, m)
    written.append(write_text(out_dir / "probe.json", json.dumps(
        {"radius_m": LATERAL_DEFAULTS["radius_m"], "description": "glass sphere, 17 µm "
         "diameter, on a tipless cantilever (synthetic sample data)"}, indent=1) + "\n"))
    return written
