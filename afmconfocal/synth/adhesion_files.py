"""Synthetic JKR approach/retract curves of a colloidal probe on a soft adhesive substrate.

The curves follow JKR with the cantilever in series, parametric in the contact
radius ``a``: indentation δ(a) and load F(a) from :mod:`afmconfocal.adhesion.jkr`,
tip position z(a) = c − δ(a) and base (measured) height
h(a) = c − δ(a) − F(a)/k, with ``c`` the undeformed surface. On approach the
free probe reaches the surface at h = c and jumps in to the stable branch at
the same height; the retract follows the stable branch until dh/da = 0, where
the probe jumps off. The minimum force on the retract is then
F(a_c) = −(3/2)πWR for any k. A linear baseline tilt (force vs height) and
Gaussian force noise are added. Some curves retract over a z range that ends
before the jump-off (the probe is still attached: the paper's 15 µm limit).

``generate`` writes a few small ``.jpk-force`` files with ``<name>.truth.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from afmconfocal.adhesion import jkr
from afmconfocal.io.jpk.writer import WriterCurve, WriterSegment, write_jpk_force
from afmconfocal.util.atomic import write_text

__all__ = ["adhesion_curve", "generate", "ADHESION_CASES"]

#: The curves ``generate`` writes: name → keyword arguments of :func:`adhesion_curve`.
ADHESION_CASES: dict[str, dict] = {
    "adhesion_jkr_w20_e100k": dict(W=20e-3, E_star=100e3),
    "adhesion_jkr_w10_e200k": dict(W=10e-3, E_star=200e3, k=0.8),
    "adhesion_jkr_w40_e150k_pause": dict(W=40e-3, E_star=150e3, k=1.5, pause_s=5.0),
    "adhesion_jkr_w5_e50k": dict(W=5e-3, E_star=50e3, k=0.5),
    "adhesion_attached_w30_e80k": dict(W=30e-3, E_star=80e3, retract_fraction=0.9),
    "adhesion_attached_w15_e120k": dict(W=15e-3, E_star=120e3, retract_fraction=0.75),
}


def _branch(W: float, E_star: float, R: float, k: float, a_max: float, n: int = 40000):
    """Stable branch from the jump-off radius a_j to a_max: (a, δ, F, h − c)."""
    a0 = jkr.zero_load_radius(R=R, E_star=E_star, W=W)
    a = np.linspace(1e-4 * a0, a_max, n)
    d = jkr.indentation_from_radius(a, R=R, E_star=E_star, W=W)
    f = jkr.force_from_radius(a, R=R, E_star=E_star, W=W)
    h = -d - f / k
    # jump-off: the last maximum of h(a) (dh/da = 0) going down from a_max
    j = int(np.argmax(h))
    return a[j:], d[j:], f[j:], h[j:]


def adhesion_curve(rng: np.random.Generator, *, W: float, E_star: float, R: float = 8.5e-6,
                   k: float = 1.0, s: float = 50e-9, z_range: float | None = None,
                   retract_fraction: float | None = None, noise: float = 0.005,
                   max_force_ratio: float = 0.5, gap: float = 2.0e-6,
                   tilt: float = 0.004, offset: float = 3e-8, points: int = 1500,
                   speed: float = 0.1e-6, surface: float = 20e-6, pause_s: float = 0.0
                   ) -> tuple[WriterCurve, dict]:
    """One approach/(pause)/retract JKR curve with the lever in series, and its truth.

    Parameters
    ----------
    rng : numpy Generator
        Noise source.
    W, E_star, R : float
        Work of adhesion (J/m²), reduced modulus (Pa), probe radius (m).
    k, s : float
        Spring constant (N/m), deflection sensitivity (m/V).
    z_range : float, optional
        Retract z range, m. A range ending before the jump-off leaves the probe
        attached. Default: the jump-off distance plus ``gap`` (the probe detaches).
    retract_fraction : float, optional
        Retract z range as a fraction of the jump-off distance (overrides ``z_range``).
    noise : float
        Gaussian force noise as a fraction of F_ad = (3/2)πWR.
    max_force_ratio : float
        Maximum compressive load as a fraction of F_ad.
    gap : float
        Probe–surface distance at the start of the approach, m.
    tilt, offset : float
        Baseline ``offset + tilt·(h − c)`` added to the force, N/m and N.
    points : int
        Points per extend/retract segment.
    speed : float
        Piezo speed, m/s (0.1 µm/s as in the paper).
    surface : float
        Undeformed surface position c on the measured-height axis, m.
    pause_s : float
        Duration of a constant-height pause between approach and retract, s (0: none).
    """
    f_ad = jkr.pull_off_force(W, R=R)
    # contact radius at the maximum load
    a_max = float(jkr.contact_radius(max_force_ratio * f_ad, R=R, E_star=E_star, W=W))
    a, d, f, hb = _branch(W, E_star, R, k, a_max)
    c = surface
    h_min = c + hb[-1]
    h_start = c + gap
    z_app = h_start - h_min
    pull_dist = float(hb[0] - hb[-1])  # retract travel from h_min to the jump-off
    z_ret = pull_dist + gap if z_range is None else z_range
    if retract_fraction is not None:
        z_ret = retract_fraction * pull_dist
    # approach: free until h = c, then the stable branch at h(a) = h (jump-in)
    h_ext = np.linspace(h_start, h_min, points)
    h_ret = np.linspace(h_min, h_min + z_ret, points)
    order = np.argsort(hb)  # hb decreases with a: sort ascending for interpolation

    def on_branch(h: np.ndarray, h_free: float) -> np.ndarray:
        ai = np.interp(h - c, hb[order], a[order])
        fi = jkr.force_from_radius(ai, R=R, E_star=E_star, W=W)
        return np.where(h - c <= h_free, fi, 0.0)

    f_ext = on_branch(h_ext, 0.0)
    h_jump = float(hb[0])  # h − c at the jump-off
    f_ret = on_branch(h_ret, h_jump)
    sig = noise * f_ad

    def measured(h: np.ndarray, fphys: np.ndarray) -> dict[str, np.ndarray]:
        fm = fphys + offset + tilt * (h - c) + sig * rng.standard_normal(h.size)
        return {"vDeflection": fm, "height": h + 2.0e-6,
                "measuredHeight": h + 1.0e-10 * rng.standard_normal(h.size)}

    dur = z_app / speed
    segs = [WriterSegment("extend", dur, measured(h_ext, f_ext), z_start=z_app, z_end=0.0,
                          setpoint_V=float(f_ext.max() / k / s))]
    if pause_s > 0:
        npz = max(int(points * pause_s / dur), 10)
        hp = np.full(npz, h_min)
        segs.append(WriterSegment("pause", pause_s, measured(hp, np.full(npz, f_ext[-1]))))
    segs.append(WriterSegment("retract", z_ret / speed, measured(h_ret, f_ret),
                              z_start=0.0, z_end=z_ret))
    detached = bool(h_ret[-1] - c > h_jump)
    # work of separation along the tip axis z = c − δ: −∫F dz from F = 0 to the jump-off
    # (or to the end of the range), on the branch a ≤ a0
    a0 = jkr.zero_load_radius(R=R, E_star=E_star, W=W)
    a_end = a[0] if detached else float(np.interp(h_ret[-1] - c, hb[order], a[order]))
    sel = (a <= a0) & (a >= a_end)
    w_sep = float(-np.trapezoid(f[sel], d[sel]))
    d0 = jkr.zero_load_indentation(R=R, E_star=E_star, W=W)
    dc = jkr.pull_off_indentation(R=R, E_star=E_star, W=W)
    reached_min = bool(h_ret[-1] - c > float(np.interp(
        jkr.pull_off_radius(R=R, E_star=E_star, W=W), a, hb)))
    truth = {
        "W_J_m2": W, "E_star_Pa": E_star, "radius_m": R, "spring_constant_N_m": k,
        "sensitivity_m_V": s, "pull_off_force_N": f_ad, "surface_height_m": c,
        "delta0_m": d0, "delta_c_m": dc, "delta_delta_m": d0 - dc,
        "jump_off_height_m": c + h_jump, "max_force_N": float(f_ext.max()),
        "min_retract_force_N": float(f_ret.min()), "detached": detached,
        "pull_off_minimum_reached": reached_min, "work_of_separation_J": w_sep,
        "noise_N": sig, "tilt_N_m": tilt, "offset_N": offset, "speed_m_s": speed,
        "retract_z_range_m": z_ret, "approach_z_range_m": z_app, "pause_s": pause_s,
        "points": points,
    }
    return WriterCurve(segs, spring_constant=k, sensitivity=s), truth


def generate(out_dir: Path, seed: int = 0) -> list[Path]:
    """Write the :data:`ADHESION_CASES` as ``.jpk-force`` files with ``.truth.json`` beside."""
    out_dir = Path(out_dir)
    rng = np.random.default_rng(seed)
    written: list[Path] = []
    for name, kwargs in ADHESION_CASES.items():
        curve, truth = adhesion_curve(rng, **kwargs)
        path = write_jpk_force(out_dir / f"{name}.jpk-force", curve)
        truth.update({"generator": "afmconfocal.synth.adhesion_files", "seed": seed})
        out = path.with_name(path.name + ".truth.json")
        write_text(out, json.dumps(truth, indent=1, sort_keys=True) + "\n")
        written += [path, out]
    return written
