"""Virtual normal approach/retract curve of the run's interface: JKR of the sphere, the
lever in series.

fem's pull-off run (:mod:`fem.apps.jkr`) is a plane-strain *cylinder*: its line force does not
convert to a sphere's pull-off by × 2R (a cylinder's P_c ∝ (μ W² R)^{1/3} per length,
a sphere's F_c = (3/2) π W R), so the curve here is the analytic JKR sphere with the
interface's adhesion energy W_ad = σ_max δ_f / 2 and the substrate's relaxed modulus
E* = 4 G∞ (incompressible), at 0.5 µm/s (the lever drift is not corrected by the
adhesion analysis: docs/notes/virtual.md measures its effect on W_ad).

Parametric in the contact radius a: δ(a), F(a) (:mod:`afmconfocal.adhesion.jkr`), tip
z = c − δ, base height h = z − F/k. The approach is free to the surface, then jumps in to
the stable branch; the retract follows the stable branch down to dh/da = 0 (where the probe
jumps off), so the most tensile force is the load-controlled minimum −(3/2) π W R for a
lever stiff enough to pass it. Thermal noise √(k_B T k) and the drift of the lever.
"""

from __future__ import annotations

import numpy as np

from afmconfocal.adhesion import jkr
from afmconfocal.io.jpk.writer import WriterCurve, WriterSegment
from afmconfocal.virtual.instruments import LEVER, Lever
from afmconfocal.virtual.result import FemResult

__all__ = ["normal_curve"]


def normal_curve(result: FemResult, rng: np.random.Generator, lever: Lever = LEVER, *,
                 speed_m_per_s: float = 0.5e-6, max_load_ratio: float = 1.0,
                 gap_m: float = 2e-6, surface_height_m: float = 30e-6
                 ) -> tuple[WriterCurve, dict] | None:
    """The approach/retract curve of ``result``'s interface and its truth (None without
    an interface).

    Parameters
    ----------
    max_load_ratio : float
        Largest compressive load as a multiple of the pull-off force (3/2) π W R.
    gap_m : float
        Free approach before the surface, m (at least the travel in contact).
    """
    W = result.W_ad_J_m2
    if W is None or W <= 0:
        return None
    R = result.radius_m
    E_star = 4.0 * result.shear_modulus_Pa
    k, s = lever.spring_constant_N_per_m, lever.sensitivity_m_per_V
    f_ad = jkr.pull_off_force(W, R=R)
    a_max = float(jkr.contact_radius(max_load_ratio * f_ad, R=R, E_star=E_star, W=W))
    a0 = jkr.zero_load_radius(R=R, E_star=E_star, W=W)
    a = np.linspace(1e-4 * a0, a_max, 40000)
    d = jkr.indentation_from_radius(a, R=R, E_star=E_star, W=W)
    f = jkr.force_from_radius(a, R=R, E_star=E_star, W=W)
    hb = -d - f / k                      # base height − c on the stable branch
    j = int(np.argmax(hb))               # jump-off: dh/da = 0
    a, d, f, hb = a[j:], d[j:], f[j:], hb[j:]
    order = np.argsort(hb)
    c = surface_height_m

    def on_branch(h: np.ndarray, h_free: float) -> tuple[np.ndarray, np.ndarray]:
        ai = np.interp(h - c, hb[order], a[order])
        fi = jkr.force_from_radius(ai, R=R, E_star=E_star, W=W)
        di = jkr.indentation_from_radius(ai, R=R, E_star=E_star, W=W)
        attached = h - c <= h_free
        return np.where(attached, fi, 0.0), np.where(attached, di, -(h - c))

    h_min = c + hb[-1]
    gap_m = max(gap_m, c - h_min)  # at least half the approach free (for the baseline)
    h_start = c + gap_m
    h_jump = float(hb[0])
    z_ret = h_jump - hb[-1] + gap_m
    rate = lever.sampling_rate_Hz
    segs, clock = [], 0.0
    for kind, h0, h1 in (("extend", h_start, h_min), ("retract", h_min, h_min + z_ret)):
        dur = abs(h1 - h0) / speed_m_per_s
        n = max(int(round(dur * rate)), 10)
        tt = clock + (np.arange(n) + 0.5) * dur / n
        h = h0 + (h1 - h0) * (np.arange(n) + 0.5) / n
        F, _ = on_branch(h, 0.0 if kind == "extend" else h_jump)
        drift = lever.drift_V_per_s * tt
        v = F + lever.force_per_V * (lever.offset_V + drift) \
            + lever.thermal_force_N * rng.standard_normal(n)
        ch = {"vDeflection": v, "height": h,
              "measuredHeight": h + lever.height_noise_m * rng.standard_normal(n),
              "hDeflection": lever.lateral_offset_V + drift
              + lever.thermal_lateral_force_N / lever.lateral_factor_N_per_V
              * rng.standard_normal(n)}
        kw = dict(z_start=abs(h1 - h0), z_end=0.0) if kind == "extend" else dict(
            z_start=0.0, z_end=abs(h1 - h0))
        segs.append(WriterSegment(kind, dur, ch, baseline_V=lever.offset_V,
                                  setpoint_V=float(max_load_ratio * f_ad / lever.force_per_V),
                                  **kw))
        clock += dur
    truth = {"kind": "virtual normal curve", "result": result.name, "model": "JKR sphere, "
             "lever in series (fem's pull-off is a plane-strain cylinder)",
             "W_ad_J_m2": W, "sigma_max_Pa": float(result.scene["interface"]["sigma_max"]),
             "delta_f_m": float(result.scene["interface"]["delta_f"]),
             "E_star_Pa": E_star, "radius_m": R, "pull_off_force_N": f_ad,
             "max_load_N": max_load_ratio * f_ad, "speed_m_per_s": speed_m_per_s,
             "spring_constant_N_per_m": k, "sensitivity_m_per_V": s,
             "thermal_force_N": lever.thermal_force_N, "surface_height_m": c,
             "jump_off_height_m": c + h_jump}
    return WriterCurve(segs, spring_constant=k, sensitivity=s), truth
