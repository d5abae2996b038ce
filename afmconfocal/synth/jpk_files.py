"""Synthetic JPK force files with ground truth (written with the project's writer).

* ``indentation_hertz.jpk-force``: one approach/retract curve of an 8.5 µm-radius
  sphere on an incompressible elastic half-space (Hertz, E = 10 kPa), with an
  adhesive retract branch, Gaussian deflection noise and a lateral channel.
* ``map_4x4_tilted.jpk-force-map``: a 4×4 back-and-forth force map over a
  tilted surface (contact height varies linearly with x and y).

The ground truth (calibration, contact height, modulus, pull-off force, grid
positions) is written beside each file as ``<name>.truth.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from afmconfocal.io.jpk.writer import (
    WriterCurve,
    WriterSegment,
    write_jpk_force,
    write_jpk_force_map,
)
from afmconfocal.util.atomic import write_text

__all__ = ["generate", "hertz_curve", "HERTZ_DEFAULTS"]

#: Parameters of the synthetic indentation curve (SI units).
HERTZ_DEFAULTS = {
    "radius_m": 8.5e-6,
    "youngs_modulus_Pa": 10e3,
    "poisson_ratio": 0.5,
    "spring_constant_N_per_m": 0.05,
    "sensitivity_m_per_V": 6.0e-8,
    "contact_height_m": 48e-6,
    "z_range_m": 4e-6,
    "indentation_target_m": 1.5e-6,
    "pull_off_force_N": 2.0e-9,
    "adhesion_range_m": 0.3e-6,
    "noise_N": 2.0e-11,
    "duration_s": 1.0,
    "points": 1000,
}


def _hertz_force(height: np.ndarray, contact: float, k: float, radius: float,
                 e_star: float) -> np.ndarray:
    """Force with the lever in series: F = (4/3) E* √R δ^1.5, δ = contact − (h + F/k).

    Solved for every height at once by bisection on F (monotone in F).
    """
    c = 4.0 / 3.0 * e_star * np.sqrt(radius)
    gap = contact - height  # indentation if the lever were rigid
    lo = np.zeros_like(gap)
    hi = np.maximum(gap, 0.0) * k + 1e-30
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        delta = np.maximum(gap - mid / k, 0.0)
        too_big = mid > c * delta**1.5
        hi = np.where(too_big, mid, hi)
        lo = np.where(too_big, lo, mid)
    return 0.5 * (lo + hi)


def hertz_curve(rng: np.random.Generator, *, contact_height_m: float | None = None,
                points: int | None = None, **overrides) -> tuple[WriterCurve, dict]:
    """An approach/retract curve and its ground truth (see :data:`HERTZ_DEFAULTS`)."""
    p = dict(HERTZ_DEFAULTS, **overrides)
    if contact_height_m is not None:
        p["contact_height_m"] = contact_height_m
    if points is not None:
        p["points"] = points
    n, k, s = int(p["points"]), p["spring_constant_N_per_m"], p["sensitivity_m_per_V"]
    e_star = p["youngs_modulus_Pa"] / (1 - p["poisson_ratio"] ** 2)
    h_end = p["contact_height_m"] - p["indentation_target_m"] - 0.2e-6
    h_start = h_end + p["z_range_m"]
    h_ext = np.linspace(h_start, h_end, n)
    f_ext = _hertz_force(h_ext, p["contact_height_m"], k, p["radius_m"], e_star)
    h_ret = h_ext[::-1].copy()
    f_ret = _hertz_force(h_ret, p["contact_height_m"], k, p["radius_m"], e_star)
    # adhesive retract branch: a well that reaches -F_po at the contact height and decays
    x = (h_ret - p["contact_height_m"]) / p["adhesion_range_m"]
    well = np.where(x < 0, np.exp(2 * x), np.clip(1 - x, 0, None) * np.exp(-x))
    f_ret = f_ret - p["pull_off_force_N"] * well
    noise = p["noise_N"]
    ext = {"vDeflection": f_ext + noise * rng.standard_normal(n), "height": h_ext,
           "measuredHeight": h_ext + 1.5e-6 + 2e-10 * rng.standard_normal(n),
           "hDeflection": 2e-3 * rng.standard_normal(n)}
    ret = {"vDeflection": f_ret + noise * rng.standard_normal(n), "height": h_ret,
           "measuredHeight": h_ret + 1.5e-6 + 2e-10 * rng.standard_normal(n),
           "hDeflection": 2e-3 * rng.standard_normal(n)}
    duration = p["duration_s"]
    curve = WriterCurve(
        [WriterSegment("extend", duration, ext, z_start=p["z_range_m"], z_end=0.0,
                       setpoint_V=float(f_ext.max() / k / s)),
         WriterSegment("retract", duration, ret, z_start=0.0, z_end=p["z_range_m"])],
        spring_constant=k, sensitivity=s)
    truth = dict(p)
    truth.update({"reduced_modulus_Pa": e_star, "max_force_N": float(f_ext.max()),
                  "min_retract_force_N": float(f_ret.min()),
                  "speed_m_per_s": p["z_range_m"] / duration,
                  "segments": [{"kind": "extend", "num_points": n, "duration_s": duration},
                               {"kind": "retract", "num_points": n, "duration_s": duration}]})
    return curve, truth


def _write_truth(path: Path, truth: dict) -> Path:
    out = path.with_name(path.name + ".truth.json")
    return write_text(out, json.dumps(truth, indent=1, sort_keys=True) + "\n")


def generate(out_dir: Path, seed: int = 0) -> list[Path]:
    """Write the synthetic JPK files and their truth into ``out_dir``."""
    out_dir = Path(out_dir)
    rng = np.random.default_rng(seed)
    written: list[Path] = []
    curve, truth = hertz_curve(rng)
    path = write_jpk_force(out_dir / "indentation_hertz.jpk-force", curve)
    truth.update({"generator": "afmconfocal.synth.jpk_files", "seed": seed})
    written += [path, _write_truth(path, truth)]

    shape, pitch = (4, 4), 5e-6
    slope = (0.05, -0.03)  # dz/dx, dz/dy of the tilted surface
    curves, per_curve = [], []
    for idx in range(shape[0] * shape[1]):
        row, kk = divmod(idx, shape[0])
        col = shape[0] - 1 - kk if row % 2 else kk
        x, y = (col + 0.5) * pitch, (row + 0.5) * pitch
        contact = HERTZ_DEFAULTS["contact_height_m"] + slope[0] * x + slope[1] * y
        c, t = hertz_curve(rng, contact_height_m=contact, points=200)
        c.position, c.position_index = (x, y), idx
        curves.append(c)
        per_curve.append({"position_index": idx, "grid_index": [col, row],
                          "position_m": [x, y], "contact_height_m": contact,
                          "max_force_N": t["max_force_N"]})
    path = write_jpk_force_map(out_dir / "map_4x4_tilted.jpk-force-map", curves,
                               grid_shape=shape, grid_size=(shape[0] * pitch, shape[1] * pitch),
                               grid_center=(shape[0] * pitch / 2, shape[1] * pitch / 2),
                               back_and_forth=True)
    written += [path, _write_truth(path, {
        "generator": "afmconfocal.synth.jpk_files", "seed": seed, "grid_shape": list(shape),
        "pitch_m": pitch, "surface_slope": list(slope), "points_per_segment": 200,
        "spring_constant_N_per_m": HERTZ_DEFAULTS["spring_constant_N_per_m"],
        "sensitivity_m_per_V": HERTZ_DEFAULTS["sensitivity_m_per_V"], "curves": per_curve})]
    return written
