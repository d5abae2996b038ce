"""Virtual friction-loop calibration: the same lever sliding on glass (μ = 0.4).

An approach to the first load, then at each setpoint load L a trace and a retrace sweep of
``scan_m`` at ``scan_speed_m_per_s``, then a retract. On glass the probe sticks until the
lever's lateral spring carries the friction force, then slides (Amontons with adhesion):
F(x) = clip(∓F_f + k_lat·x, −F_f, F_f) with F_f = μ (L + F_adh) — so the loop's half-width
is μ (L + F_adh) / α volts. The lateral signal also carries an offset, a topography tilt
(the same on both sweeps at a position, so it cancels in the half-width), 1 % crosstalk of
the vertical signal, the drift and the thermal noise of :class:`~afmconfocal.virtual.Lever`.
The vertical signal is the load held by the feedback, plus the thermal noise. The
setpoints are written relative to a zero baseline (L = k·s·V_setpoint).
"""

from __future__ import annotations

import numpy as np

from afmconfocal.io.jpk.writer import WriterCurve, WriterSegment
from afmconfocal.lateral.calibration import MU_GLASS
from afmconfocal.virtual.instruments import LEVER, Lever

__all__ = ["calibration_loops", "GLASS_LOADS_N"]

#: Setpoint loads of the friction loops, N.
GLASS_LOADS_N = (20e-9, 60e-9, 100e-9, 150e-9, 200e-9, 250e-9)


def calibration_loops(rng: np.random.Generator, lever: Lever = LEVER, *, mu: float = MU_GLASS,
                      adhesion_N: float = 8e-9, loads_N: tuple[float, ...] = GLASS_LOADS_N,
                      scan_m: float = 5e-6, scan_speed_m_per_s: float = 5e-6,
                      tilt_V_per_m: float = 2e3, crosstalk: float = 0.01
                      ) -> tuple[WriterCurve, dict]:
    """Friction loops of ``lever`` on glass and their truth.

    Returns
    -------
    curve : WriterCurve
    truth : dict
        α, μ, F_adh, loads and the true half-widths (V).
    """
    k, s, a = lever.spring_constant_N_per_m, lever.sensitivity_m_per_V, lever.lateral_factor_N_per_V
    rate = lever.sampling_rate_Hz
    ks = lever.force_per_V
    clock = [0.0]

    def times(dur: float) -> np.ndarray:
        n = max(int(round(dur * rate)), 10)
        t = clock[0] + (np.arange(n) + 0.5) * dur / n
        clock[0] += dur
        return t

    def channels(t: np.ndarray, load: np.ndarray, lateral_N: np.ndarray, x: np.ndarray,
                 height: np.ndarray) -> dict[str, np.ndarray]:
        n = len(t)
        drift = lever.drift_V_per_s * t
        v = load + ks * drift + lever.thermal_force_N * rng.standard_normal(n)
        h = (lever.lateral_offset_V + drift + tilt_V_per_m * x + crosstalk * v / ks
             + (lateral_N + lever.thermal_lateral_force_N * rng.standard_normal(n)) / a)
        return {"vDeflection": v, "height": height,
                "measuredHeight": height + lever.height_noise_m * rng.standard_normal(n),
                "hDeflection": h}

    h0 = 30e-6
    app_dur = 2e-6 / 1e-6
    t = times(app_dur)
    u = (t - t[0]) / app_dur
    glass_contact = 0.8  # fraction of the approach at which the probe touches the glass
    load = np.where(u > glass_contact, loads_N[0] * (u - glass_contact) / (1 - glass_contact), 0)
    height = h0 + 2e-6 * (1 - u) - load / k
    segs = [WriterSegment("extend", app_dur, channels(t, load, 0 * t, 0 * t, height),
                          setpoint_V=loads_N[0] / ks, baseline_V=0.0, z_start=2e-6, z_end=0.0)]
    widths = []
    sweep = scan_m / scan_speed_m_per_s
    for L in loads_N:
        F_f = mu * (L + adhesion_N)
        widths.append(F_f / a)
        for style, sign in (("trace", 1.0), ("retrace", -1.0)):
            t = times(sweep)
            travel = scan_speed_m_per_s * (t - t[0] + 0.5 * sweep / len(t))
            x = travel if sign > 0 else scan_m - travel
            f = sign * np.clip(-F_f + lever.lateral_stiffness_N_per_m * travel, -F_f, F_f)
            ch = channels(t, np.full_like(t, L), f, x, np.full_like(t, h0 - L / k))
            segs.append(WriterSegment(style, sweep, ch, setpoint_V=L / ks, baseline_V=0.0,
                                      segment_type=f"friction-{style}",
                                      x_start=0.0 if sign > 0 else scan_m,
                                      x_end=scan_m if sign > 0 else 0.0))
    t = times(app_dur)
    u = (t - t[0]) / app_dur
    L_end = loads_N[-1]
    load = np.where(u < 0.2, L_end * (1 - u / 0.2), 0.0)
    height = h0 + 2e-6 * u - load / k
    segs.append(WriterSegment("retract", app_dur, channels(t, load, 0 * t, 0 * t, height),
                              baseline_V=0.0, z_start=0.0, z_end=2e-6))
    truth = {"kind": "virtual calibration", "surface": "glass", "alpha_N_per_V": a,
             "mu_ref": mu, "adhesion_N": adhesion_N, "loads_N": list(loads_N),
             "halfwidths_V": widths, "slope_V_per_N": mu / a, "scan_m": scan_m,
             "scan_speed_m_per_s": scan_speed_m_per_s, "spring_constant_N_per_m": k,
             "sensitivity_m_per_V": s, "thermal_lateral_force_N": lever.thermal_lateral_force_N,
             "sampling_rate_Hz": rate}
    return WriterCurve(segs, spring_constant=k, sensitivity=s), truth
